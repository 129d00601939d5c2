"""The rig's force loop checked as the admittance gains are, the identification law's guards, and the
checks a configuration's plan does before any motion (backend.session.kinds.identification.plan)."""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pytest

from backend.identification.force_loop import DEFAULT_FORCE_GAIN, ForceLoop, check_force_gain, closed_loop_matrix
from backend.identification.records import parse_configuration
from backend.identification.subject import TABLE2_SUBJECT
from backend.session.errors import SessionError
from backend.session.identification_law import IdentificationForceSpec
from backend.session.kinds.identification import plan
from backend.session.law import LawFault
from hardware.node.plant import make_plant
from hardware.plants.leg3dof import TABLE2_GEOMETRY, TABLE3_NOMINAL, configuration_angles_rad
from hardware.profiles import load_rig_profile

RIG = ForceLoop(kp=DEFAULT_FORCE_GAIN, tau_a_s=0.2, air_stiffness_N_per_m=1e4, period_s=0.016)
LIMITS = {"stroke_m": [-0.125, 0.125], "max_interaction_force_N": 300.0}


def _info():
    return make_plant("pneumatic", period_s=0.016, profile=load_rig_profile("seed-002")).info()


@pytest.mark.parametrize("configuration", [1, 2, 3, 4])
def test_the_default_gain_is_stable_and_the_bound_is_the_lags(configuration):
    pose = configuration_angles_rad(configuration)
    verdict = check_force_gain(RIG, TABLE2_GEOMETRY, TABLE3_NOMINAL, pose)
    assert verdict.ok and verdict.force_pole_abs < 0.5
    # The lag alone loses the loop at kp = (1 + a) / (1 - a), a = exp(-T / tau_a): about 25; the
    # air spring on the leg moves it by a few per cent.
    a = math.exp(-RIG.period_s / RIG.tau_a_s)
    assert verdict.kp_max == pytest.approx((1 + a) / (1 - a), rel=0.05)
    unstable = ForceLoop(verdict.kp_max * 1.05, RIG.tau_a_s, RIG.air_stiffness_N_per_m, RIG.period_s)
    assert np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(unstable, TABLE2_GEOMETRY, TABLE3_NOMINAL, pose)))) > 1.0


def test_an_unstable_gain_is_refused_with_the_nearest_stable_one_which_passes():
    pose = configuration_angles_rad(2)
    verdict = check_force_gain(ForceLoop(40.0, 0.2, 1e4, 0.016), TABLE2_GEOMETRY, TABLE3_NOMINAL, pose)
    assert not verdict.ok and "stable region" in verdict.reason
    nearest = ForceLoop(verdict.nearest_stable_kp, 0.2, 1e4, 0.016)
    assert check_force_gain(nearest, TABLE2_GEOMETRY, TABLE3_NOMINAL, pose).ok
    with pytest.raises(ValueError, match="kp"):
        ForceLoop(float("nan"), 0.2, 1e4, 0.016)


def test_the_law_plays_the_force_and_faults_outside_the_band_or_the_limit():
    law = IdentificationForceSpec((5.0, -5.0), limit_m=0.02, max_force_N=50.0).build(0.016)
    state = (0.001, 0.0, 3.0, 2e5, 2e5, 0.0)
    assert law.control(state, 0.0)[0] == (5.0, 0.0)
    assert law.control(state, 0.016)[0] == (-5.0, 0.0)
    assert law.control(state, 0.032)[0] == (0.0, 0.0)  # after the excitation: no force
    assert law.command_flags == 2
    with pytest.raises(LawFault, match="safe band"):
        law.control((-0.021, 0.0, 3.0, 2e5, 2e5, 0.0), 0.0)
    with pytest.raises(LawFault, match="patient's limit"):
        law.control((0.0, 0.0, 51.0, 2e5, 2e5, 0.0), 0.0)
    with pytest.raises(ValueError):
        law.set_gains({"K_ad_N_per_m": 1.0})


def test_a_plan_refuses_before_any_motion():
    info = _info()
    config = parse_configuration("2")
    ok = plan(info=info, patient_limits=LIMITS, subject=TABLE2_SUBJECT, configuration=config, estimate=TABLE3_NOMINAL,
              duration_s=5.0, seed=1)
    assert len(ok.force_N) == round(5.0 / 0.016) and max(abs(f) for f in ok.force_N) <= 300.0
    assert ok.design["predicted_peak_m"] == pytest.approx(0.01, rel=1e-3)
    assert ok.geometry == asdict(TABLE2_GEOMETRY) and ok.force_loop["ok"]
    kwargs = dict(info=info, subject=TABLE2_SUBJECT, configuration=config, estimate=TABLE3_NOMINAL, duration_s=5.0, seed=1)
    with pytest.raises(SessionError, match="would clip") as clip:
        plan(patient_limits={**LIMITS, "max_interaction_force_N": 5.0}, **kwargs)
    assert clip.value.status == 422
    with pytest.raises(SessionError, match="safe band"):
        plan(patient_limits={**LIMITS, "stroke_m": [-0.01, 0.125]}, **kwargs)
    with pytest.raises(SessionError, match="Nearest stable gain"):
        plan(patient_limits=LIMITS, force_gain=40.0, **kwargs)
    knee = make_plant("knee_exo", period_s=0.01).info()
    with pytest.raises(SessionError, match="not a pneumatic rig") as not_rig:
        plan(patient_limits=LIMITS, **{**kwargs, "info": knee})
    assert not_rig.value.status == 409


def test_a_session_error_survives_the_compute_pool():
    import pickle

    back = pickle.loads(pickle.dumps(SessionError(422, "would clip")))
    assert (back.status, back.message, str(back)) == (422, "would clip", "would clip")

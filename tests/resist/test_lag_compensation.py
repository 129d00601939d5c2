"""Lag compensation of the patient-torque estimate (beyond seed 001) and the torque-vector headline.

Eqs. 13-14 make tau_p_hat(k) the patient's torque of sample k-1; with
``lag_compensation="predict"`` the law acts on its one-step linear prediction.
Simulation results only (no timing): about 15 s in all.
"""

from typing import get_args

import numpy as np
import pytest

from backend.patient.schemas import default_limits
from backend.resist.cli import main
from backend.resist.controller import LAG_COMPENSATIONS, CableController, ConfigError, ControllerConfig
from backend.resist.simulate import SimulationSetup, simulate
from backend.session.cable_law import cable_law_spec
from backend.session.schemas import CableSettings
from hardware.node.plant import make_plant
from hardware.sim.cable_robot import CableRobotConfig, CableRobotSimulator

#: Seed 0 and the seed with the most knee losses of bench/opposition_seeds.py (seed 4).
SEEDS = (0, 4)


@pytest.fixture(scope="module")
def runs():
    return {(seed, comp): simulate(SimulationSetup(seed=seed, lag_compensation=comp))
            for seed in SEEDS for comp in LAG_COMPENSATIONS}


def test_predicting_the_patient_torque_raises_the_knee_share(runs):
    """bench/opposition_seeds.py: +0.50 to +1.00 points at the knee on seeds 0-9 (seed 0: 96.10 -> 97.05 %,
    seed 4: 95.50 -> 96.15 %); the late-estimate losses fall to the one sample before any estimate."""
    for seed in SEEDS:
        paper, predicted = runs[(seed, "none")].metrics, runs[(seed, "predict")].metrics
        assert paper["lag_compensation"] == "none" and predicted["lag_compensation"] == "predict"
        knee_paper, knee_predicted = paper["opposition_fraction_per_joint"][1], predicted["opposition_fraction_per_joint"][1]
        assert knee_predicted > knee_paper, (seed, knee_paper, knee_predicted)
        assert predicted["opposition_fraction_per_joint"][0] >= paper["opposition_fraction_per_joint"][0]
        assert predicted["opposition_fraction"] >= paper["opposition_fraction"]
        late_paper = paper["opposition_losses_per_joint"]["late_estimate"][1]
        late_predicted = predicted["opposition_losses_per_joint"]["late_estimate"][1]
        assert late_predicted < late_paper, (seed, late_paper, late_predicted)
        # What the law acts on is closer to the torque it opposes.
        assert predicted["rms_tau_patient_law_error_Nm"][1] < paper["rms_tau_patient_law_error_Nm"][1]
        # Still within the force limits of Table 4.
        assert predicted["max_force_step_N"] <= 2.0 and 0.1 <= predicted["min_force_N"] <= predicted["max_force_N"] <= 100.0


def test_the_only_late_estimate_left_is_before_any_estimate(runs):
    for seed in SEEDS:
        r = runs[(seed, "predict")]
        late = np.flatnonzero(np.sign(r.tau_patient_law_Nm[:, 1]) != np.sign(r.tau_patient_Nm[:, 1]))
        assert late.tolist() == [0], (seed, late)


def test_the_headline_is_the_torque_vector_reading_of_the_per_sample_arrays(runs):
    for (seed, comp), r in runs.items():
        m = r.metrics
        tp, tc = r.tau_patient_Nm, r.tau_cable_Nm
        opposed = np.sign(tp) * np.sign(tc) < 0
        assert m["opposition_fraction"] == np.mean(np.sum(tp * tc, axis=1) < 0), (seed, comp)
        assert m["opposition_fraction_per_joint"] == opposed.mean(axis=0).tolist(), (seed, comp)
        assert m["opposition_fraction_pooled"] == opposed.mean(), (seed, comp)


def test_the_paper_law_acts_on_the_estimate_and_the_prediction_is_one_taylor_step():
    sim = CableRobotSimulator(CableRobotConfig(seed=3))
    sim.start_patient_effort()
    paper = CableController(ControllerConfig())
    predicted = CableController(ControllerConfig(lag_compensation="predict"))
    hats = []
    for k in range(300):
        m = sim.measure()
        a, b = paper.step(m), predicted.step(m)
        assert a.tau_p_law_Nm == a.tau_p_hat_Nm
        assert b.tau_p_hat_Nm == a.tau_p_hat_Nm  # the estimate itself (eq. 18) is the same
        hats.append(b.tau_p_hat_Nm)
        if k < 2:  # tau_p_hat(0) is eq. 42's placeholder: no trend until two estimates exist
            assert b.tau_p_law_Nm == b.tau_p_hat_Nm
        else:
            assert b.tau_p_law_Nm == tuple(2.0 * h - p for h, p in zip(hats[-1], hats[-2]))
        sim.apply(b.forces_N)
        sim.advance(0.01)


def test_an_unknown_lag_compensation_is_refused_before_any_motion(capsys):
    with pytest.raises(ConfigError, match="lag_compensation"):
        ControllerConfig(lag_compensation="extrapolate").validate()
    with pytest.raises(ConfigError, match="lag_compensation"):
        SimulationSetup(lag_compensation="extrapolate").validate()
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--lag-compensation", "extrapolate"])
    assert exc.value.code == 2 and "--lag-compensation" in capsys.readouterr().err
    # The session settings accept exactly the controller's choices.
    assert set(get_args(CableSettings.model_fields["lag_compensation"].annotation)) == set(LAG_COMPENSATIONS)
    with pytest.raises(ValueError, match="lag_compensation"):
        CableSettings(lag_compensation="extrapolate")


@pytest.mark.parametrize("comp", LAG_COMPENSATIONS)
def test_live_shares_compare_the_estimate_with_the_cables_torque_of_the_same_sample(comp):
    """The live law's shares: tau_p_hat(k) (the torque of sample k-1) against the cables' torque of k-1."""
    plant = make_plant("cable", period_s=0.01)
    spec = cable_law_spec(mode="active-resistive", settings=CableSettings(lag_compensation=comp),
                          device_info=plant.info(), patient_limits=default_limits())
    assert spec.lag_compensation == comp
    law = spec.build(0.01)
    assert law.controller.config.lag_compensation == comp
    rows = []
    for i in range(300):
        command, row = law.control(plant.read(), i * 0.01)
        plant.write(command)
        plant.advance(0.01)
        rows.append(row)
    col = {name: np.array([r[i] for r in rows]) for i, name in enumerate(spec.channels)}
    tp = np.column_stack([col["tau_patient_hip_Nm"], col["tau_patient_knee_Nm"]])[1:]
    tc = np.column_stack([col["tau_cable_hip_Nm"], col["tau_cable_knee_Nm"]])[:-1]
    assert col["opposition_share"][-1] == pytest.approx(np.mean(np.sum(tp * tc, axis=1) < 0))
    assert col["opposition_share_hip"][-1] == pytest.approx(np.mean(tp[:, 0] * tc[:, 0] < 0))
    assert col["opposition_share_knee"][-1] == pytest.approx(np.mean(tp[:, 1] * tc[:, 1] < 0))
    assert col["opposition_share"][0] == 0.0  # nothing to compare before the first estimate
    assert col["opposition_share"][-1] > 0.9

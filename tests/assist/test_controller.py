"""The per-sample controller and the gain checks a session start runs."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from backend.assist.admittance import TABLE2_PARAMS
from backend.assist.controller import (
    KneeExoController,
    PassiveTrajectory,
    UnsafeGains,
    check_gains,
    check_schedule_gains,
    knee_design_params,
)
from backend.assist.design import design
from backend.assist.fuzzy import TskSchedule
from hardware.plants.knee_exo import linearise, sea_length_change_m
from hardware.sim.knee_exo import KneeExoSimConfig, KneeExoSimulator, PatientModel

KNEE = knee_design_params()


@pytest.fixture(scope="module")
def knee_design():
    return design(KNEE, 10.0, 0.3, edges_rad_s=(0.0, 3.73, 3.98, 10.0), exo=None)


def test_transparent_gains_leave_the_spring_undeflected():
    c = KneeExoController("active-resistive", KNEE, fallback_gains=(1.0, 0.0))
    for phi in (0.0, 0.3, 1.1):
        assert c.step((phi, 2.0)) == pytest.approx(sea_length_change_m(phi), abs=1e-15)


def test_small_angles_follow_eq_34_mapped_to_the_motor():
    rho = linearise().rho_m_per_rad
    c = KneeExoController("active-resistive", KNEE, fallback_gains=(0.8, -0.02))
    phi, phi_d = 1e-4, 1e-3
    assert c.step((phi, phi_d)) == pytest.approx(rho * (0.8 * phi - 0.02 * phi_d), rel=1e-3)


def test_unusable_measurement_gives_the_safe_state():
    c = KneeExoController("active-resistive", KNEE, fallback_gains=(0.9, 0.0))
    assert c.step(None) is None
    assert c.step((math.nan, 0.0)) is None
    assert c.step((0.1, math.inf)) is None


def test_gains_breaking_a_stability_bound_are_named():
    r = check_gains(TABLE2_PARAMS, 1.9995, 0.0011)  # the paper's fast rule as printed
    assert not r.ok and "stiffness bound" in r.reason and "K_a = -1849.3" in r.reason
    r = check_gains(TABLE2_PARAMS, 1.0, 0.002)
    assert not r.ok and "damping bound beta < 0.00183727" in r.reason
    r = check_gains(TABLE2_PARAMS, 0.99, 0.0, band_rad_s=(0.0, 3.0))
    assert not r.ok and "resist instead of assisting" in r.reason
    r = check_gains(TABLE2_PARAMS, 1.0031, 0.0011, band_rad_s=(0.0, 3.73), delta=0.3)
    assert not r.ok and "comfort bound" in r.reason  # the paper's slow rule breaks delta = 0.3
    assert check_gains(TABLE2_PARAMS, 1.0015, 0.0006).ok


def test_controller_refuses_unsafe_gains():
    bad = TskSchedule((0.0, 3.73, 3.98, 10.0), (0.02, 0.02), (1.0031, 1.0020, 1.9995), (0.0011, 0.0013, 0.0011))
    with pytest.raises(UnsafeGains, match=r"rule 1 \(0-3.75 rad/s\): .*comfort bound"):
        KneeExoController("active-assisted", TABLE2_PARAMS, schedule=bad, fallback_gains=(1.0, 0.0))
    with pytest.raises(UnsafeGains, match="resistive gains must have alpha <= 1"):
        KneeExoController("active-resistive", KNEE, fallback_gains=(1.2, 0.0))
    with pytest.raises(ValueError, match="unknown mode"):
        KneeExoController("turbo", KNEE)


def test_designed_schedule_passes_the_start_check(knee_design):
    assert check_schedule_gains(KNEE, knee_design.schedule, 0.3, 10.0).ok


def _session(controller, patient, seconds):
    sim = KneeExoSimulator(KneeExoSimConfig(emg=None, seed=2), patient)
    out = []
    for _ in range(int(seconds * 1000)):
        m = sim.measure()
        sim.apply(controller.step(m) if controller else None)
        sim.advance(0.001)
        out.append(m)
    return np.array(out)


def test_passive_mode_tracks_the_trajectory():
    traj = PassiveTrajectory(frequency_rad_s=1.5, amplitude_rad=0.3, mean_rad=0.35, ramp_s=1.0)
    c = KneeExoController("passive", KNEE, trajectory=traj)
    m = _session(c, PatientModel(active=False), 6.0)
    t = np.arange(m.shape[0]) * 0.001
    ref = np.array([traj.at(x)[0] for x in t])
    err = m[2000:, 0] - ref[2000:]
    assert np.sqrt(np.mean(err**2)) < 0.02
    assert np.all(m[:, 7] == 0.0)  # the relaxed patient does nothing: the exo moves the leg


def test_resistive_mode_makes_the_patient_work_harder():
    patient = PatientModel(frequency_rad_s=2.0, weakness=0.0)
    free = _session(None, patient, 4.0)
    c = KneeExoController("active-resistive", KNEE, fallback_gains=(0.7, -0.01))
    res = _session(c, patient, 4.0)
    rms = lambda x: float(np.sqrt(np.mean(x[1500:, 7] ** 2)))
    assert rms(res) > 1.3 * rms(free)


def test_frequency_estimate_in_a_session_and_step_cost(knee_design):
    c = KneeExoController("active-assisted", KNEE, schedule=knee_design.schedule,
                          fallback_gains=(knee_design.ofac.alpha, knee_design.ofac.beta))
    _session(c, PatientModel(frequency_rad_s=8.0), 3.0)
    assert c.omega_hat_rad_s == pytest.approx(8.0, rel=0.03)
    assert (c.alpha, c.beta) == pytest.approx(knee_design.schedule.gains(c.omega_hat_rad_s))
    m = (0.3, 1.0) + (0.0,) * 9
    per_step = []
    for _ in range(5):  # best of five batches: the CPU is shared
        t0 = time.perf_counter()
        for _ in range(1000):
            c.step(m)
        per_step.append((time.perf_counter() - t0) / 1000)
    assert min(per_step) < 100e-6  # about 10 us measured

"""A whole simulated session with the paper's parameters (Tables 2-4, eqs. 41-49), several seeds."""

import math

import numpy as np
import pytest

from backend.resist.calibration import CALIBRATION_MOTION, calibrate
from backend.resist.controller import CableController, ConfigError
from backend.resist.force_distribution import LimitsError
from backend.resist.simulate import OVERRIDE_NAMES, SimulationSetup, simulate
from hardware.plants.cable_leg import GeometryError, InnateTorqueModel, ReferenceMotion
from hardware.sim.cable_robot import CableRobotSimulator

SEEDS = (0, 1, 2, 3, 4)


@pytest.fixture(scope="module")
def runs():
    return {seed: simulate(SimulationSetup(seed=seed, duration_s=20.0)) for seed in SEEDS}


def test_every_cable_force_stays_in_its_limits_at_every_sample(runs):
    for r in runs.values():
        f = r.forces_N
        assert f.shape == (2000, 4)
        assert np.all(f >= 0.1) and np.all(f <= 100.0)
        steps = np.abs(np.diff(np.vstack([[0.1] * 4, f]), axis=0))
        assert np.all(steps <= 2.0)
        assert r.metrics["max_force_step_N"] <= 2.0 and r.metrics["min_force_N"] >= 0.1


def test_cables_oppose_the_patients_torque(runs):
    """The measured shares, with floors just under them (they fail if the law gets worse).

    Measured with the paper's parameters over 20 s, seeds 0-4: hip 99.95 % (the one lost
    sample is k = 0, before any estimate), knee 95.55-96.75 %, both joints pooled
    97.75-98.35 % (mean 98.08 %), joint-torque vector (tau_p . tau_cable < 0) 99.95 %.
    The paper reports 99.7 %; per joint the knee does not get there, and
    test_why_the_knee_falls_short_of_the_paper documents why.
    """
    for seed, r in runs.items():
        m = r.metrics
        hip, knee = m["opposition_fraction_per_joint"]
        assert hip >= 0.999, seed
        assert m["opposition_fraction_torque_vector"] >= 0.999, seed
        assert knee >= 0.955, (seed, knee)
        assert m["opposition_fraction"] >= 0.977, (seed, m["opposition_fraction"])
    pooled = np.mean([r.metrics["opposition_fraction"] for r in runs.values()])
    assert pooled >= 0.980, pooled


def test_why_the_knee_falls_short_of_the_paper(runs):
    """The knee's patient torque changes sign 20 times in 20 s and the law only sees it one sample late.

    Eqs. 13-14 give tau_p_hat(k) from the sensors of sample k - 1, so just after every sign
    change of tau_p the law opposes the old sign: at least 15 knee samples (0.75 %) are
    lost whatever the gains (measured 16-19, k = 0 included). The commanded knee torque tau_d has the
    opposing sign in 97.6-98.35 % of the samples; the 2 N step limit loses a further
    1.6-2.1 % (commanded sign right, cables not there yet).
    """
    for seed, r in runs.items():
        m = r.metrics
        assert m["patient_torque_sign_changes"] == [0, 20], seed
        hip_est, knee_est = m["estimate_sign_agreement_per_joint"]
        assert hip_est >= 0.999 and 0.985 <= knee_est <= 1 - 15 / 2000, (seed, knee_est)
        cmd_hip, cmd_knee = m["commanded_opposition_fraction_per_joint"]
        assert cmd_hip >= 0.999 and cmd_knee >= 0.975, (seed, cmd_knee)
        assert m["opposition_fraction_per_joint"][1] < cmd_knee, seed


def test_even_pure_torque_opposition_keeps_the_knee_under_99_percent():
    """alpha = 1 (cables = -K_tau tau_p_hat exactly): pooled 99.15 %, knee 98.35 % (seed 0).

    The commanded share then equals the estimate's sign agreement (an identity of eq. 24
    with alpha = I), which the one-sample-late estimate caps below 99.25 % at the knee; so
    the paper's 99.7 % pooled per joint (knee >= 99.45 %) is out of reach of this law with
    these parameters. This is the only change of eq. 41 that meets 99 % pooled.
    """
    r = simulate(SimulationSetup.from_overrides({"alpha": 1.0}, seed=0))
    m = r.metrics
    assert m["commanded_opposition_fraction_per_joint"] == m["estimate_sign_agreement_per_joint"]
    assert m["estimate_sign_agreement_per_joint"][1] <= 1 - 15 / 2000
    assert m["opposition_fraction_per_joint"][1] < 0.99
    assert m["opposition_fraction"] >= 0.99, m["opposition_fraction"]
    assert m["max_force_N"] <= 100.0 and m["min_force_N"] >= 0.1 and m["max_force_step_N"] <= 2.0


def test_estimated_patient_torque_follows_the_simulated_one(runs):
    for r in runs.values():
        err = r.metrics["rms_tau_patient_estimation_error_Nm"]
        rms = r.metrics["rms_tau_patient_Nm"]
        assert err[0] < 1e-6 * rms[0]  # exact model, no innate hip torque: eq. 14 is exact
        assert err[1] < 0.03 * rms[1]  # the knee carries the tau_m fit error
        fit = r.metrics["tau_m_fit"]
        assert fit["rms_error_held_out_vs_true_Nm"][1] < 0.5 * fit["rms_true_tau_m_held_out_Nm"][1]


def test_the_robot_reduces_the_motion_as_in_fig5(runs):
    for r in runs.values():
        amp, ref = r.metrics["amplitude_rad"], r.metrics["reference_amplitude_rad"]
        assert amp[0] < ref[0] and amp[1] < ref[1]


def test_innate_torque_only_near_the_knee_threshold_as_in_fig7(runs):
    lo_knee = InnateTorqueModel().knee_range_rad[0]
    for r in runs.values():
        assert np.all(r.tau_m_Nm[:, 0] == 0.0)
        active = np.abs(r.tau_m_Nm[:, 1]) > 0
        assert np.any(active)
        # Non-zero only close to the threshold (within a sample's motion of it).
        assert np.all(r.theta_rad[active, 1] < lo_knee + 0.05)


def test_cable_torque_tracks_the_command(runs):
    for r in runs.values():
        err = r.metrics["rms_cable_torque_error_Nm"]
        rms = np.sqrt(np.mean(r.tau_d_Nm**2, axis=0))
        assert err[0] < 0.1 * rms[0] and err[1] < 0.2 * rms[1]


def _opposition_with_current_patient_torque(setup):
    """Per-joint opposition when the law is fed tau_p(k) itself instead of eq. 14's tau_p_hat(k).

    A reading experiment, not a controller: it peeks at the simulated patient's torque of the
    coming period (restoring the random generator), which no sensor can deliver.
    """
    robot_cfg, base = setup.robot_config(), setup.controller_config()
    cal = calibrate(CableRobotSimulator(robot_cfg), base, setup.calibration_duration_s, motion=CALIBRATION_MOTION)
    ref = calibrate(CableRobotSimulator(robot_cfg), base, setup.duration_s, motion=None)
    sim = CableRobotSimulator(robot_cfg)
    patient = sim.start_patient_effort(ref.tau_d_Nm, setup.patient, ReferenceMotion())
    patient.periodic_steps = 200
    ctrl = CableController(setup.controller_config(cal.fit))
    estimate = ctrl.estimator.update
    coming = [0.0, 0.0]

    def update(*args):
        return (*estimate(*args)[:4], coming[0], coming[1])

    ctrl.estimator.update = update
    opposing = []
    for _ in range(round(setup.duration_s / setup.period_s)):
        saved = (patient.k, list(patient.tau), list(patient.tau_r_prev), sim._rng.bit_generator.state)
        coming[:] = patient.next()
        patient.k, patient.tau, patient.tau_r_prev = saved[0], saved[1], saved[2]
        sim._rng.bit_generator.state = saved[3]
        out = ctrl.step(sim.measure())
        sim.apply(out.forces_N)
        sim.advance(setup.period_s)
        assert tuple(sim.truth["tau_p"]) == tuple(coming)
        opposing.append(np.sign(sim.truth["tau_p"]) * np.sign(sim.truth["tau_cable"]) < 0)
    return np.mean(opposing, axis=0)


@pytest.mark.slow
def test_the_papers_997_needs_the_current_patient_torque_and_alpha_1():
    """The reading that reaches the paper's 99.7 % pooled per joint (seed 0, about 8 s).

    alpha = 1 with the current tau_p: hip 100 %, knee 99.55 %, pooled 99.78 %. Either change
    alone falls short: alpha = 0.8 with the current tau_p gives knee 97.2 % (pooled 98.6 %);
    alpha = 1 with eq. 14's late estimate gives knee 98.35 % (pooled 99.15 %).
    """
    hip, knee = _opposition_with_current_patient_torque(SimulationSetup.from_overrides({"alpha": 1.0}, seed=0))
    assert hip >= 0.999 and knee >= 0.994 and (hip + knee) / 2 >= 0.997, (hip, knee)
    hip, knee = _opposition_with_current_patient_torque(SimulationSetup(seed=0))
    assert knee < 0.98 and (hip + knee) / 2 < 0.99, (hip, knee)


@pytest.mark.parametrize(
    "overrides, error",
    [
        ({"F_min": 150.0}, LimitsError),
        ({"d3": 0.0, "d4": 0.0, "w3": 0.0, "w4": 0.0}, GeometryError),
        ({"K_d": -1.0}, ValueError),
        ({"N_d": 2.5}, ConfigError),
        ({"warp": 1.0}, ConfigError),
    ],
)
def test_bad_setups_are_rejected_before_any_motion(overrides, error):
    with pytest.raises(error):
        SimulationSetup.from_overrides(overrides).validate()


def test_every_override_name_is_accepted():
    values = {name: 1.0 for name in OVERRIDE_NAMES}
    for name in OVERRIDE_NAMES:
        SimulationSetup.from_overrides({name: values[name] if name != "N_d" else 2})


def test_other_modes_run():
    passive = simulate(SimulationSetup(mode="passive", duration_s=4.0, calibration_duration_s=4.0))
    assert np.all(passive.tau_patient_Nm == 0.0)
    assert math.isfinite(passive.metrics["rms_tracking_error_rad"][0])
    assisted = simulate(SimulationSetup(mode="active-assisted", duration_s=4.0, calibration_duration_s=4.0))
    # The robot helps: the cable torque mostly has the patient's sign.
    assert assisted.metrics["opposition_fraction"] < 0.5

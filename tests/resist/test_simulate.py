"""A whole simulated session with the paper's parameters (Tables 2-4, eqs. 41-49), several seeds."""

import math

import numpy as np
import pytest

from backend.resist.calibration import CALIBRATION_MOTION, calibrate
from backend.resist.controller import CableController, ConfigError
from backend.resist.force_distribution import LimitsError, force_bounds
from backend.resist.simulate import OVERRIDE_NAMES, SimulationSetup, simulate
from hardware.plants.cable_leg import GeometryError, InnateTorqueModel, ReferenceMotion, cable_jacobian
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

    Measured with the paper's parameters over 20 s, seeds 0-4: the headline
    ``opposition_fraction``, the joint-torque vector reading (tau_p . tau_cable < 0),
    99.95 % (the one lost sample is k = 0, before any estimate), the paper's 99.7 % met;
    per joint hip 99.95 %, knee 95.5-96.7 %; both joints pooled 97.725-98.325 % (mean
    98.03 %; seeds 5-9: 97.9-98.05 %), under the 99 % the issue asked of the pooled
    reading. An audit of the implementation against the paper found no mistake behind
    it, and none of the readings the paper leaves open reaches 99 % per joint
    (backend/resist/simulate.py lists them with their shares).
    test_why_the_knee_falls_short_of_the_paper says why.
    """
    for seed, r in runs.items():
        m = r.metrics
        hip, knee = m["opposition_fraction_per_joint"]
        assert hip >= 0.999, seed
        assert m["opposition_fraction"] >= 0.999, seed
        assert knee >= 0.955, (seed, knee)
        assert m["opposition_fraction_pooled"] >= 0.977, (seed, m["opposition_fraction_pooled"])
    pooled = np.mean([r.metrics["opposition_fraction_pooled"] for r in runs.values()])
    assert pooled >= 0.980, pooled


def test_why_the_knee_falls_short_of_the_paper(runs):
    """Every knee sample that is not opposed, by reason (seeds 0-4; they add up).

    The knee's patient torque changes sign 20 times in 20 s (eq. 43 with Table 2 makes the
    knee torque cross zero twice per cycle), the hip's never. The knee loses 65-89 of its
    2000 samples:

    * late estimate, 15-18: eqs. 13-14 give tau_p_hat(k) from the sensors of sample k - 1, so
      right after a sign change the law opposes the old sign (k = 0 included);
    * commanded sign, 18-32: the estimate has the right sign but tau_d of eqs. 24-25 does
      not oppose: near a crossing the knee's command is the small difference of terms of
      about 2 N m that the hip's torques put on the knee through M^-1;
    * force limits, 32-41: tau_d opposes but 2 N steps cannot turn the cables' knee torque
      round in time (test_force_limit_losses_are_where_no_cable_extends_the_knee).

    The commanded knee torque opposes in 97.6-98.35 % of the samples.
    """
    for seed, r in runs.items():
        m = r.metrics
        assert m["patient_torque_sign_changes"] == [0, 20], seed
        hip_est, knee_est = m["estimate_sign_agreement_per_joint"]
        assert hip_est >= 0.999 and 0.985 <= knee_est <= 1 - 15 / 2000, (seed, knee_est)
        cmd_hip, cmd_knee = m["commanded_opposition_fraction_per_joint"]
        assert cmd_hip >= 0.999 and cmd_knee >= 0.975, (seed, cmd_knee)
        assert m["opposition_fraction_per_joint"][1] < cmd_knee, seed
        losses = m["opposition_losses_per_joint"]
        assert [losses[k][0] for k in ("late_estimate", "commanded_sign", "force_limits")] == [1, 0, 0], seed
        late, law, limits = (losses[k][1] for k in ("late_estimate", "commanded_sign", "force_limits"))
        assert late + law + limits == round(2000 * (1 - m["opposition_fraction_per_joint"][1])), seed
        assert 15 <= late <= 19 and law <= 33 and limits <= 42 and late + law + limits <= 90, (seed, late, law, limits)


def test_force_limit_losses_are_where_no_cable_extends_the_knee(runs):
    """Where tau_d opposes but the cables do not (seed 0): right after the knee's patient torque
    turns to flexion, which only cable 4 can oppose, and at those poses (hip flexed 15-22 deg)
    its knee moment arm is 0-5 cm against cable 3's 4.5-6.3 cm of flexion, so the cables' knee
    torque falls by at most 0.22 N m per sample while the patient's rises at 15-50 N m/s. At
    none of these samples could any force within the 2 N step box have extended the knee.
    """
    r = runs[0]
    tp, tc, td, th = r.tau_patient_Nm[:, 1], r.tau_cable_Nm[:, 1], r.tau_d_Nm[:, 1], r.tau_patient_hat_Nm[:, 1]
    lost = ~(np.sign(tp) * np.sign(tc) < 0)
    limits = np.flatnonzero(lost & (np.sign(th) == np.sign(tp)) & (np.sign(tp) * np.sign(td) < 0))
    assert limits.size == r.metrics["opposition_losses_per_joint"]["force_limits"][1] > 0
    assert np.all(tp[limits] > 0)  # the patient flexes the knee: the cables must extend it
    B = np.array([cable_jacobian(t) for t in r.theta_rad[limits]])
    assert np.all(B[:, 1, 3] > -0.05) and np.all(B[:, 1, 2] > 0.04)
    assert np.all(np.degrees(r.theta_rad[limits, 0]) < -14.0)
    assert np.all(np.diff(tc)[limits - 1] > -0.23)
    assert np.max(np.diff(tp)[limits - 1]) > 0.4  # N m per 10 ms
    # Not the distribution's choice: no force inside the step box around f(k - 1) (eqs. 28-29)
    # gives any knee-extension torque at these samples.
    for k, b in zip(limits, B):
        lo, hi = force_bounds(r.forces_N[k - 1], 0.1, 100.0, 2.0)
        assert np.sum(np.minimum(b[1] * lo, b[1] * hi)) >= 0.0, k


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
    assert m["opposition_fraction_pooled"] >= 0.99, m["opposition_fraction_pooled"]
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


_NO_INNATE = InnateTorqueModel(hip_stiffness_Nm_per_rad2=0, knee_stiffness_Nm_per_rad2=0, tissue_stiffness_Nm_per_rad2=0,
                                hip_damping_Nms_per_rad3=0, knee_damping_Nms_per_rad3=0, tissue_damping_Nms_per_rad3=0)


@pytest.mark.slow
@pytest.mark.parametrize(
    "reading, kwargs, pooled_range",
    [
        # tau_r as eq. 43's inverse dynamics (a passive run that tracks perfectly): gentler knee crossings,
        # the cables follow the command, but the command's sign is wrong longer.
        ("inverse-dynamics tau_r", dict(patient_reference="inverse-dynamics"), (0.971, 0.976)),
        # Fig. 3 unknown: no innate torque at all, or the knee's threshold at full extension (0 deg).
        ("no innate torque", dict(innate=_NO_INNATE), (0.976, 0.979)),
        ("knee threshold 0 deg", dict(innate=InnateTorqueModel(knee_range_rad=(0.0, math.radians(130.0)))), (0.976, 0.979)),
        # The 5 % innate-torque uncertainty left out (calibration, tau_r and training).
        ("no 5 % uncertainty", dict(innate_tolerance=0.0), (0.979, 0.982)),
    ],
)
def test_readings_the_paper_leaves_open_stay_under_99_percent(reading, kwargs, pooled_range):
    """Seed 0, about 3 s each. backend/resist/simulate.py lists these and the readings that need
    code changes (omega_dot_d, the integrator, eq. 3's printed M11, Table 3's sign conventions...)."""
    m = simulate(SimulationSetup(seed=0, **kwargs)).metrics
    lo, hi = pooled_range
    assert lo <= m["opposition_fraction_pooled"] <= hi < 0.99, (reading, m["opposition_fraction_pooled"])
    assert m["opposition_fraction"] >= 0.999, reading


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
    assert assisted.metrics["opposition_fraction"] < 0.5 and assisted.metrics["opposition_fraction_pooled"] < 0.5

"""Torque estimation (eqs. 13-18) and the tau_m calibration (eqs. 17, 19)."""

import json

import numpy as np
import pytest

from backend.resist.calibration import CALIBRATION_MOTION, CalibrationError, InnateTorqueFit, calibrate, fit_innate_torque
from backend.resist.controller import CableController, ControllerConfig
from backend.resist.estimation import innate_torque_samples
from hardware.plants.cable_leg import InnateTorqueModel, innate_torque
from hardware.sim.cable_robot import CableRobotConfig, CableRobotSimulator


@pytest.fixture(scope="module")
def calibration():
    return calibrate(CableRobotSimulator(CableRobotConfig(seed=11)))


@pytest.fixture(scope="module")
def held_out():
    # The plain eq. 43 motion, another seed: not used for the fit.
    return calibrate(CableRobotSimulator(CableRobotConfig(seed=12)), motion=None, duration_s=8.0)


def test_body_torque_estimate_is_the_previous_samples_torque_with_an_exact_model():
    sim = CableRobotSimulator(CableRobotConfig(seed=5))
    sim.start_patient_effort()
    ctrl = CableController(ControllerConfig())
    truth_prev = None
    worst = 0.0
    for _ in range(300):
        out = ctrl.step(sim.measure())
        if truth_prev is not None:
            body = np.array(truth_prev["tau_p"]) + np.array(truth_prev["tau_m"])
            worst = max(worst, float(np.max(np.abs(np.array(out.tau_hat_Nm) - body))))
        sim.apply(out.forces_N)
        sim.advance(0.01)
        truth_prev = sim.truth
    assert worst < 1e-9  # eq. 14 recovers tau(k-1) exactly when the model is the plant


def test_logged_innate_torque_is_the_true_one(calibration):
    # eq. 17 solved for tau_m, on the relaxed patient; the truth includes the 5 % tolerance.
    true = np.array([innate_torque(t, w) for t, w in zip(calibration.theta_rad, calibration.omega_rad_per_s)])
    err = calibration.tau_m_Nm - true
    assert np.max(np.abs(err)) <= 0.05 * np.max(np.abs(true)) + 1e-9


def test_fit_follows_tau_m_on_held_out_motion(calibration, held_out):
    fit = calibration.fit
    pred = fit.evaluate_many(held_out.theta_rad, held_out.omega_rad_per_s)
    true = np.array([innate_torque(t, w) for t, w in zip(held_out.theta_rad, held_out.omega_rad_per_s)])
    rms_err = np.sqrt(np.mean((pred - true) ** 2, axis=0))
    rms_true = np.sqrt(np.mean(true**2, axis=0))
    # The hip never reaches its thresholds (Fig. 7): tau_m1 = 0 and the fit says so.
    assert rms_true[0] == 0.0 and rms_err[0] < 1e-6
    # The knee: the fit explains most of tau_m on motion it has not seen.
    assert rms_true[1] > 0.1 and rms_err[1] < 0.5 * rms_true[1]
    # and it is close to the 5 % noise floor on its own data.
    assert fit.rms_residual_Nm[1] < 0.15


def test_fit_round_trips_through_json(calibration):
    fit = calibration.fit
    again = InnateTorqueFit.from_dict(json.loads(json.dumps(fit.to_dict())))
    assert again == fit
    assert again.evaluate(-0.2, 0.05, 0.3, -0.4) == fit.evaluate(-0.2, 0.05, 0.3, -0.4)


@pytest.mark.parametrize("mutate", [lambda d: d.update(version=99), lambda d: d.pop("coef_hip"),
                                    lambda d: d.update(coef_knee=d["coef_knee"][:-1]),
                                    lambda d: d.update(coef_hip=[float("nan")] * len(d["coef_hip"]))])
def test_malformed_fit_is_rejected(calibration, mutate):
    data = calibration.fit.to_dict()
    mutate(data)
    with pytest.raises(CalibrationError):
        InnateTorqueFit.from_dict(data)


def test_fit_needs_real_motion():
    with pytest.raises(CalibrationError, match="too few"):
        fit_innate_torque(np.zeros((10, 2)), np.zeros((10, 2)), np.zeros((10, 2)))
    with pytest.raises(CalibrationError, match="did not move"):
        fit_innate_torque(np.zeros((100, 2)), np.zeros((100, 2)), np.zeros((100, 2)))


def test_fit_recovers_a_known_innate_model_from_clean_samples():
    rng = np.random.default_rng(0)
    model = InnateTorqueModel()
    th = np.column_stack([rng.uniform(-1.0, 0.1, 3000), rng.uniform(-0.05, 1.2, 3000)])
    om = rng.normal(size=(3000, 2))
    tm = np.array([innate_torque(t, w, model) for t, w in zip(th, om)])
    fit = fit_innate_torque(th, om, tm)
    test_th = np.column_stack([rng.uniform(-0.9, 0.0, 500), rng.uniform(0.0, 1.1, 500)])
    test_om = rng.normal(size=(500, 2)) * 0.8
    true = np.array([innate_torque(t, w, model) for t, w in zip(test_th, test_om)])
    err = fit.evaluate_many(test_th, test_om) - true
    assert np.sqrt(np.mean(err**2)) < 0.1 * np.sqrt(np.mean(true**2))


def test_calibration_manoeuvre_covers_the_joints_independently():
    (h_lo, _), (_, k_hi) = CALIBRATION_MOTION.angle_range_rad()
    scales = np.array([CALIBRATION_MOTION.hip_scales, CALIBRATION_MOTION.knee_scales])
    assert abs(np.corrcoef(scales)[0, 1]) < 0.5  # not the single path of eq. 43
    # The knee to eq. 43's full 45 deg; the hip to 0.6 of its 60 deg (the cables saturate beyond).
    assert h_lo == pytest.approx(-0.6 * np.pi / 3) and k_hi == pytest.approx(np.pi / 4)


def test_calibration_manoeuvre_keeps_the_knee_near_its_reference():
    """With the full hip swing the cables saturated and the knee swung to about 100 deg."""
    from backend.calibration.simulate import simulate_manoeuvre

    frames = simulate_manoeuvre(seed=0, idle_frames=1)
    knee_deg = np.degrees(frames.values[:, 2])
    assert knee_deg.max() < 50.0, knee_deg.max()


def test_innate_samples_need_matching_shapes():
    with pytest.raises(ValueError):
        innate_torque_samples(np.zeros((5, 2)), np.zeros((5, 2)), np.zeros((5, 2)), np.zeros((4, 4)))

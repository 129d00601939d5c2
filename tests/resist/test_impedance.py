"""The impedance law of eqs. 21-25 and its gain validation."""

import numpy as np
import pytest

from backend.resist.impedance import GainError, ImpedanceGains, commanded_torque


def _random_inputs(rng):
    A = rng.normal(size=(2, 2))
    M = A @ A.T + 0.3 * np.eye(2)
    return (M[0, 0], M[0, 1], M[1, 1]), tuple(rng.normal(size=2) * 5), tuple(rng.normal(size=2) * 3), tuple(
        rng.normal(size=2) * 3), tuple(rng.normal(size=2) * 0.1), tuple(rng.normal(size=2)), tuple(rng.normal(size=2) * 4)


@pytest.mark.parametrize("gains", [ImpedanceGains(), ImpedanceGains.active_assisted(), ImpedanceGains.passive(),
                                   ImpedanceGains.active_resistive(alpha=(0.3, 0.9), K_tau=(1.5, 0.2), M_d=(2.0, 0.5))])
def test_tau_d_of_eq24_satisfies_the_impedance_relation_of_eq21(gains):
    # With B f = tau_d and the model's acceleration omega' = M^-1(-bias + tau_d + tau_hat),
    # beta tau_d = (I - alpha)(M_d (omega_d' - omega') + C_d w~ + K_d th~) + s alpha K_tau tau_p_hat.
    rng = np.random.default_rng(0)
    for _ in range(50):
        (m11, m12, m22), bias, tau_hat, tau_p, th_err, w_err, wd_dot = _random_inputs(rng)
        tau_d = np.array(commanded_torque(gains, (m11, m12, m22), bias, tau_hat, tau_p, th_err, w_err, wd_dot))
        M = np.array([[m11, m12], [m12, m22]])
        acc = np.linalg.solve(M, -np.array(bias) + tau_d + np.array(tau_hat))
        a, kt = np.array(gains.alpha), np.array(gains.K_tau)
        md, cd, kd, beta = (np.array(v) for v in (gains.M_d_Nms2_per_rad, gains.C_d_Nms_per_rad, gains.K_d_Nm_per_rad, gains.beta))
        rhs = (1 - a) * (md * (np.array(wd_dot) - acc) + cd * np.array(w_err) + kd * np.array(th_err)) + gains.torque_sign * a * kt * np.array(tau_p)
        np.testing.assert_allclose(beta * tau_d, rhs, atol=1e-9)


def test_passive_mode_is_computed_torque_with_the_error_dynamics_of_eq44():
    g = ImpedanceGains.passive()
    rng = np.random.default_rng(1)
    (m11, m12, m22), bias, tau_hat, _, th_err, w_err, wd_dot = _random_inputs(rng)
    tau_d = np.array(commanded_torque(g, (m11, m12, m22), bias, tau_hat, (9.0, 9.0), th_err, w_err, wd_dot))
    M = np.array([[m11, m12], [m12, m22]])
    # The error then obeys M_d w~' + C_d w~ + K_d th~ = 0 (eq. 44) ...
    acc = np.linalg.solve(M, -np.array(bias) + tau_d + np.array(tau_hat))
    err_acc = np.array(wd_dot) - acc
    np.testing.assert_allclose(1.0 * err_acc + 12.0 * np.array(w_err) + 25.0 * np.array(th_err), 0.0, atol=1e-9)
    # ... whose characteristic polynomial s^2 + 12 s + 25 is stable: omega_n = 5 rad/s, zeta = 1.2.
    roots = np.roots([1.0, 12.0, 25.0])
    assert np.all(roots.real < 0)
    assert np.sqrt(25.0) == 5.0 and 12.0 / (2 * np.sqrt(25.0)) == pytest.approx(1.2)


def test_resistive_law_opposes_the_patient_torque_at_rest():
    # At rest on the desired state, with no gravity, the only term is -alpha K_tau tau_p (through A^-1).
    g = ImpedanceGains()
    tau_d = commanded_torque(g, (2.0, 0.5, 0.2), (0.0, 0.0), (3.0, 1.0), (3.0, 1.0), (0, 0), (0, 0), (0, 0))
    assert np.dot(tau_d, (3.0, 1.0)) < 0
    assisted = commanded_torque(ImpedanceGains.active_assisted(), (2.0, 0.5, 0.2), (0.0, 0.0), (3.0, 1.0), (3.0, 1.0),
                                (0, 0), (0, 0), (0, 0))
    assert np.dot(assisted, (3.0, 1.0)) > 0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(alpha=-0.1), "alpha"),
        (dict(K_tau=-1.0), "K_tau must be >= 0"),
        (dict(C_d_Nms_per_rad=(12.0, -3.0)), "C_d"),
        (dict(K_d_Nm_per_rad=-25.0), "K_d"),
        (dict(M_d_Nms2_per_rad=0.0), "M_d"),
        (dict(N_d=0), "N_d"),
        (dict(N_d=1.5), "N_d"),
        (dict(mode="turbo"), "unknown mode"),
        (dict(beta=0.0, alpha=1.0), "undefined"),
        (dict(K_tau=0.0), "K_tau > 0"),
        (dict(mode="passive"), "alpha = 0"),
        (dict(alpha=float("nan")), "finite"),
    ],
)
def test_bad_gains_are_rejected_with_a_clear_message(kwargs, message):
    with pytest.raises(GainError, match=message):
        ImpedanceGains(**kwargs)


def test_passive_tracking_needs_stiffness():
    with pytest.raises(GainError, match="K_d > 0"):
        ImpedanceGains.passive(K_d=0.0)

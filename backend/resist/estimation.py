"""Joint-torque estimation of seed 001 (eqs. 13-18).

The torque sensors measure tau_net (eq. 12) one sample late. With the model of
the leg (Table 2) the body torque of the previous sample follows (eq. 14)::

    tau_hat(k) = tau_net(k-1) + C'' omega(k-1) + K theta(k-1) + g(k-1) - B(k-1) f(k-1)

and the patient's share is what the innate joint torques do not explain
(eq. 18): ``tau_p_hat(k) = tau_hat(k) - tau_m_hat``. The paper evaluates
tau_m_hat "at the current theta, omega"; since tau_hat(k) is the torque of
sample k-1, this module evaluates the fit at (theta, omega)(k-1), so both terms
refer to the same instant (a choice; the difference is one sample).

Pure computation, no I/O.
"""

from __future__ import annotations

import math

import numpy as np

from hardware.plants.cable_leg import TABLE2_PATIENT, TABLE3_CABLES, CableGeometry, LegParameters, _jacobian_into, leg_terms

__all__ = ["body_torque_estimate", "innate_torque_samples", "TorqueEstimator"]


def body_torque_estimate(
    tau_net_prev_Nm, theta_prev_rad, omega_prev_rad_per_s, cable_torque_prev_Nm, leg: LegParameters = TABLE2_PATIENT
) -> np.ndarray:
    """tau_hat(k) of eq. 14 from the sample k-1 values.

    Parameters
    ----------
    tau_net_prev_Nm : array_like (2,)
        Torque sensor readings of sample k-1.
    theta_prev_rad, omega_prev_rad_per_s : array_like (2,)
        Joint state of sample k-1.
    cable_torque_prev_Nm : array_like (2,)
        ``B(k-1) f(k-1)``.
    leg : LegParameters
        The model (Table 2).

    Examples
    --------
    >>> body_torque_estimate([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]).tolist()
    [0.0, 0.0]
    """
    tn = np.asarray(tau_net_prev_Nm, dtype=float)
    t = np.asarray(theta_prev_rad, dtype=float)
    w = np.asarray(omega_prev_rad_per_s, dtype=float)
    bf = np.asarray(cable_torque_prev_Nm, dtype=float)
    *_, g1, g2 = leg_terms(leg, float(t[0]), float(t[1]), 0.0, 0.0)
    return np.array(
        [
            tn[0] + leg.C1_Nms_per_rad * w[0] + leg.K1_Nm_per_rad * t[0] + g1 - bf[0],
            tn[1] + leg.C2_Nms_per_rad * w[1] + leg.K2_Nm_per_rad * t[1] + g2 - bf[1],
        ]
    )


def innate_torque_samples(
    tau_net_Nm, theta_rad, omega_rad_per_s, forces_N, leg: LegParameters = TABLE2_PATIENT, cables: CableGeometry = TABLE3_CABLES
) -> np.ndarray:
    """tau_m at logged samples of a relaxed patient (eq. 17 solved for tau_m).

    ``tau_m(k) = tau_net(k) + C'' omega(k) + K theta(k) + g(k) - B(k) f(k)``, all arrays
    with one row per sample (tau_net, theta, omega: (n, 2); forces: (n, 4)).
    """
    tn = np.asarray(tau_net_Nm, dtype=float)
    th = np.asarray(theta_rad, dtype=float)
    om = np.asarray(omega_rad_per_s, dtype=float)
    f = np.asarray(forces_N, dtype=float)
    if not (tn.shape == th.shape == om.shape and tn.ndim == 2 and tn.shape[1] == 2 and f.shape == (tn.shape[0], 4)):
        raise ValueError("need tau_net, theta, omega of shape (n, 2) and forces of shape (n, 4)")
    out = np.empty_like(tn)
    b = [0.0] * 8
    for k in range(tn.shape[0]):
        t1, t2 = float(th[k, 0]), float(th[k, 1])
        *_, g1, g2 = leg_terms(leg, t1, t2, 0.0, 0.0)
        _jacobian_into(cables, leg, t1, t2, b)
        bf1 = b[0] * f[k, 0] + b[1] * f[k, 1] + b[2] * f[k, 2] + b[3] * f[k, 3]
        bf2 = b[4] * f[k, 0] + b[5] * f[k, 1] + b[6] * f[k, 2] + b[7] * f[k, 3]
        out[k, 0] = tn[k, 0] + leg.C1_Nms_per_rad * om[k, 0] + leg.K1_Nm_per_rad * t1 + g1 - bf1
        out[k, 1] = tn[k, 1] + leg.C2_Nms_per_rad * om[k, 1] + leg.K2_Nm_per_rad * t2 + g2 - bf2
    return out


class TorqueEstimator:
    """tau_hat, tau_m_hat and tau_p_hat per sample (eqs. 14, 18), plain floats.

    Call :meth:`update` once per sample with the new measurement; it remembers
    the previous joint state and cable torque it needs.

    Parameters
    ----------
    leg : LegParameters
        The model.
    innate_fit : object with ``evaluate(t1, t2, w1, w2) -> (phi1, phi2)``, optional
        The calibrated tau_m model (eq. 19); without it tau_m_hat = 0.

    Examples
    --------
    >>> e = TorqueEstimator()
    >>> e.update((1.0, 2.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))   # the first sample has no past
    (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    >>> e.update((1.0, 2.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    (1.0, 2.0, 0.0, 0.0, 1.0, 2.0)
    """

    def __init__(self, leg: LegParameters = TABLE2_PATIENT, innate_fit=None):
        self.leg = leg
        self.innate_fit = innate_fit
        self._prev = None  # (t1, t2, w1, w2, bf1, bf2) of sample k-1

    def reset(self) -> None:
        """Forget the previous sample."""
        self._prev = None

    def update(self, tau_net_prev, theta, omega, cable_torque_prev):
        """One sample: returns ``(tau_hat1, tau_hat2, tau_m1, tau_m2, tau_p1, tau_p2)``.

        ``tau_net_prev`` is the sensor value delivered now (sample k-1);
        ``theta``, ``omega`` the state now (k); ``cable_torque_prev`` is
        ``B(k-1) f(k-1)``, which the caller knows from its last command.
        """
        leg = self.leg
        prev = self._prev
        self._prev = (theta[0], theta[1], omega[0], omega[1])
        if prev is None:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0  # eq. 42: tau = 0 at the start
        t1, t2, w1, w2 = prev
        s1 = math.sin(t1)
        g2 = leg.m2_kg * leg.gravity_m_per_s2 * leg.c2 * leg.l2_m * math.sin(t1 + t2)
        g1 = (leg.m1_kg * leg.c1 + leg.m2_kg) * leg.gravity_m_per_s2 * leg.l1_m * s1 + g2
        th1 = tau_net_prev[0] + leg.C1_Nms_per_rad * w1 + leg.K1_Nm_per_rad * t1 + g1 - cable_torque_prev[0]
        th2 = tau_net_prev[1] + leg.C2_Nms_per_rad * w2 + leg.K2_Nm_per_rad * t2 + g2 - cable_torque_prev[1]
        if self.innate_fit is not None:
            m1, m2 = self.innate_fit.evaluate(t1, t2, w1, w2)
        else:
            m1 = m2 = 0.0
        return th1, th2, m1, m2, th1 - m1, th2 - m2

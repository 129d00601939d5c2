"""The closed loop of seed 002 (eqs. 31-32) assembled with python-control, point by point.

An independent route to the spectral radius, not through the reduced
polynomial Delta(z): the tests check the fast maps against it, and the
benchmark measures the fast maps against it.
"""

from __future__ import annotations

import control as ct
import numpy as np

from backend.stability.admittance_loop import (
    RigParameters,
    admittance_coefficients,
    continuous_state_space,
    controller_coefficients,
)

__all__ = ["control_loop_spectral_radius"]


def control_loop_spectral_radius(p: RigParameters, K_ad: float, C_ad: float) -> float:
    """Spectral radius of the closed loop built with ``sample_system`` and ``feedback``."""
    A, B, C = continuous_state_space(p)
    T = p.period_s
    plant = ct.sample_system(ct.ss(A, B, C, np.zeros((2, 1))), T, method="zoh")  # u_c -> [x, F]
    bc1, bc2 = controller_coefficients(p)
    g1 = ct.tf([bc1, bc2], [1.0, 0.0], T)
    a0, a1, a2 = (float(v) for v in admittance_coefficients(K_ad, C_ad, p.M_ad_kg, T))
    g_ad = ct.tf([1.0, 0.0, 0.0], [a0, a1, a2], T)
    # e = x_d + G_ad F - x with x_d = 0; u_c = k x + G1 e  (eq. 31)
    error = ct.ss([], [], [], [[1.0, 1.0]], T) * ct.append(ct.ss([], [], [], [[-1.0]], T), ct.tf2ss(g_ad))
    controller = ct.tf2ss(g1) * error + ct.ss([], [], [], [[p.actuator_stiffness_N_per_m, 0.0]], T)
    loop = ct.feedback(plant, controller, sign=+1)
    return float(np.max(np.abs(ct.poles(loop))))

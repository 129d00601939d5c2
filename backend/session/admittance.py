"""Position-based admittance controller of seed 002 (eqs. 12, 14-16, 31).

Pure computation: one call per control period, no I/O.  Per period ``n``::

    delta_x(n) = G_ad(z) F(n)           (eq. 16, backward difference)
    x_c(n)     = x_d(n) + delta_x(n)    (eq. 15)
    u_c(n)     = k x(n) + G_1(z) [x_c(n) - x(n)]   (eq. 31, G_1 of eq. 12)

u_c stands for k*x_e, the actuator's stiffness equilibrium times its stiffness:
the k*x term cancels the gas spring so that the PD alone sets the piston force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["AdmittanceGains", "InnerPdGains", "AdmittanceController", "ControllerOutput"]


@dataclass(frozen=True)
class AdmittanceGains:
    """M_ad, C_ad, K_ad of eq. 14 in SI units."""

    K_ad_N_per_m: float
    C_ad_N_s_per_m: float
    M_ad_kg: float = 0.0

    def __post_init__(self) -> None:
        values = (self.K_ad_N_per_m, self.C_ad_N_s_per_m, self.M_ad_kg)
        if not all(math.isfinite(v) and v >= 0 for v in values):
            raise ValueError("admittance gains must be finite and non-negative")
        if not any(v > 0 for v in values):
            raise ValueError("at least one admittance gain must be positive")


@dataclass(frozen=True)
class InnerPdGains:
    """K_P, K_D of the inner position loop G_1 (eq. 11)."""

    Kp_N_per_m: float
    Kd_N_s_per_m: float


@dataclass(frozen=True, slots=True)
class ControllerOutput:
    """What one control period produced."""

    u_c_N: float
    x_c_m: float
    delta_x_m: float


class AdmittanceController:
    """The discrete admittance + PD loop, stepped once per period.

    Parameters
    ----------
    gains : AdmittanceGains
    pd : InnerPdGains
    period_s : float
        T_PWM; the backward-difference rule s = (z - 1)/(z T) uses it.
    x_c_limits_m : (float, float)
        x_c is clipped to this range (device stroke, narrowed by clinical limits).

    Examples
    --------
    >>> c = AdmittanceController(AdmittanceGains(1000.0, 0.0), InnerPdGains(1e4, 0.0), 0.016)
    >>> round(c.step(x_d_m=0.0, x_m=0.0, force_N=10.0, stiffness_N_per_m=0.0).x_c_m, 6)
    0.01
    """

    def __init__(
        self,
        gains: AdmittanceGains,
        pd: InnerPdGains,
        period_s: float,
        x_c_limits_m: tuple[float, float] = (-math.inf, math.inf),
    ):
        self.period_s = period_s
        self.pd = pd
        self.x_c_limits_m = x_c_limits_m
        self._dx1 = 0.0  # delta_x(n-1)
        self._dx2 = 0.0  # delta_x(n-2)
        self._e1 = 0.0  # e(n-1) of the PD
        self.set_gains(gains)

    def set_gains(self, gains: AdmittanceGains) -> None:
        """Change the admittance (eq. 16 coefficients); the filter memory is kept."""
        t = self.period_s
        self.gains = gains
        self._a0 = gains.M_ad_kg / t**2 + gains.C_ad_N_s_per_m / t + gains.K_ad_N_per_m
        self._a1 = -(2.0 * gains.M_ad_kg / t**2 + gains.C_ad_N_s_per_m / t)
        self._a2 = gains.M_ad_kg / t**2

    def step(self, *, x_d_m: float, x_m: float, force_N: float, stiffness_N_per_m: float) -> ControllerOutput:
        """One period of eqs. 16, 15, 12 and 31."""
        dx = (force_N - self._a1 * self._dx1 - self._a2 * self._dx2) / self._a0
        self._dx2, self._dx1 = self._dx1, dx
        lo, hi = self.x_c_limits_m
        x_c = min(max(x_d_m + dx, lo), hi)
        e = x_c - x_m
        b_c1 = self.pd.Kp_N_per_m + self.pd.Kd_N_s_per_m / self.period_s
        b_c2 = -self.pd.Kd_N_s_per_m / self.period_s
        u_c = stiffness_N_per_m * x_m + b_c1 * e + b_c2 * self._e1
        self._e1 = e
        return ControllerOutput(u_c, x_c, dx)

"""Integral admittance of the unassisted and OFAC-assisted knee (seed 000, eqs. 33-35, 37-38).

Pure computation on the 1-DOF model of the paper's Fig. 7: the human limb
(``M_h``, ``B_h``, ``K_h``) coupled through the series elastic actuator
(``K_s``, ``B_s``) to the motor position ``x_m``. In the knee's own
coordinates ``x_h`` is the knee angle, ``F_h`` the net muscle torque, and the
SEA values are the rotational ones (``rho^2 K_s``, ``rho^2 B_s`` of eq. 31).

Unassisted (``x_m = x_h``, the spring never deflects)::

    Y_u(s) = 1 / (M_h s^2 + B_h s + K_h)                         (eq. 33)

Assisted by OFAC, ``x_md = alpha x_h + beta x_h_dot`` (eq. 34)::

    Y_a(s) = 1 / (M_a s^2 + B_a s + K_a)                         (eq. 35)
    M_a = M_h - beta B_s
    B_a = B_h - beta K_s - (alpha - 1) B_s
    K_a = K_h - K_s (alpha - 1)

The point-wise assistance ratio is ``PA = |Y_a|/|Y_u| - 1`` (eq. 38); the
assistance ratio ``A`` is its mean over a band (eq. 37). The comfort bound
is on the relative phase lag ``|(angle Y_a - angle Y_u) / angle Y_u|``
(eq. 36, printed with a script L where the phase is meant; digest 000.3). At
``w = 0`` both phases vanish; the ratio there is its limit
``|B_a/K_a - B_h/K_h| / (B_h/K_h)``.

The two stability bounds of eq. 36 are the Routh-Hurwitz conditions on
``K_a > 0`` (``alpha < 1 + K_h/K_s``) and on ``B_a, M_a > 0``
(``beta < min((B_h - B_s (alpha-1))/K_s, M_h/B_s)``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "OneDofParams",
    "TABLE2_PARAMS",
    "InvalidParameters",
    "assisted_coefficients",
    "admittance",
    "pointwise_assistance",
    "phase_lag_ratio",
    "assistance_ratio",
    "stability_margins",
    "alpha_max",
    "beta_max",
]


class InvalidParameters(ValueError):
    """Model parameters that do not describe a physical limb and actuator."""


@dataclass(frozen=True)
class OneDofParams:
    """The 1-DOF human + SEA model of eq. 33-35, SI rotational units.

    Parameters
    ----------
    M_h_kg_m2 : float
        Inertia of the limb about the knee [kg m^2] (``M_h``, ``I_h`` of Table 2).
    B_h_N_m_s_per_rad : float
        Damping of the limb [N m s/rad].
    K_h_N_m_per_rad : float
        Stiffness of the limb (passive tissue and gravity) [N m/rad].
    K_s_N_m_per_rad : float
        SEA stiffness seen at the knee [N m/rad] (``rho^2 K_s`` for a linear spring).
    B_s_N_m_s_per_rad : float
        SEA damping seen at the knee [N m s/rad].

    Raises
    ------
    InvalidParameters
        If a value is not finite, ``M_h``, ``K_h``, ``K_s`` are not positive or
        a damping is negative.

    Examples
    --------
    >>> round(TABLE2_PARAMS.natural_frequency_rad_s, 3)
    4.023
    """

    M_h_kg_m2: float
    B_h_N_m_s_per_rad: float
    K_h_N_m_per_rad: float
    K_s_N_m_per_rad: float
    B_s_N_m_s_per_rad: float

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidParameters(f"{name} must be a finite number, got {value!r}")
        for name in ("M_h_kg_m2", "K_h_N_m_per_rad", "K_s_N_m_per_rad"):
            if getattr(self, name) <= 0:
                raise InvalidParameters(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("B_h_N_m_s_per_rad", "B_s_N_m_s_per_rad"):
            if getattr(self, name) < 0:
                raise InvalidParameters(f"{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def natural_frequency_rad_s(self) -> float:
        """Undamped natural frequency of the unassisted limb, ``sqrt(K_h/M_h)``."""
        return math.sqrt(self.K_h_N_m_per_rad / self.M_h_kg_m2)

    def as_dict(self) -> dict[str, float]:
        """The parameters by field name (SI)."""
        return asdict(self)


#: Table 2 of seed 000 (human values; the paper does not add the exo's own
#: I_e, B_e, K_e, and the digest's re-computation of the rules works without them).
TABLE2_PARAMS = OneDofParams(3.38, 3.5, 54.7, 1905.0, 9.47)


def assisted_coefficients(params: OneDofParams, alpha, beta):
    """``(M_a, B_a, K_a)`` of eq. 35 (broadcasts over array gains).

    Examples
    --------
    >>> [round(float(v), 4) for v in assisted_coefficients(TABLE2_PARAMS, 1.0, 0.0)]
    [3.38, 3.5, 54.7]
    """
    p = params
    alpha = np.asarray(alpha, dtype=float)
    beta = np.asarray(beta, dtype=float)
    m = p.M_h_kg_m2 - beta * p.B_s_N_m_s_per_rad
    b = p.B_h_N_m_s_per_rad - beta * p.K_s_N_m_per_rad - (alpha - 1.0) * p.B_s_N_m_s_per_rad
    k = p.K_h_N_m_per_rad - p.K_s_N_m_per_rad * (alpha - 1.0)
    return m, b, k


def _denominator(m, b, k, w):
    # M (jw)^2 + B jw + K: the impedance; the admittance is its inverse.
    return (k - m * w * w) + 1j * (b * w)


def admittance(params: OneDofParams, w_rad_s, alpha=1.0, beta=0.0) -> np.ndarray:
    """``Y(jw)`` of eq. 35 (eq. 33 with the defaults ``alpha = 1, beta = 0``).

    Examples
    --------
    >>> round(abs(complex(admittance(TABLE2_PARAMS, 0.0))), 5)
    0.01828
    """
    m, b, k = assisted_coefficients(params, alpha, beta)
    w = np.asarray(w_rad_s, dtype=float)
    return 1.0 / _denominator(m, b, k, w)


def pointwise_assistance(params: OneDofParams, w_rad_s, alpha, beta) -> np.ndarray:
    """Point-wise assistance ratio ``PA(w) = |Y_a|/|Y_u| - 1`` (eq. 38).

    ``alpha``, ``beta`` and ``w_rad_s`` broadcast against each other.

    Examples
    --------
    >>> float(pointwise_assistance(TABLE2_PARAMS, 2.0, 1.0, 0.0))
    0.0
    """
    p = params
    w = np.asarray(w_rad_s, dtype=float)
    du = np.abs(_denominator(p.M_h_kg_m2, p.B_h_N_m_s_per_rad, p.K_h_N_m_per_rad, w))
    m, b, k = assisted_coefficients(p, alpha, beta)
    return du / np.abs(_denominator(m, b, k, w)) - 1.0


def _phase_lag(m, b, k, w):
    # Phase lag of 1/(k - m w^2 + j b w), in (0, pi) when b > 0: arctan2 of
    # the impedance's imaginary and real parts (no wrapping for b w > 0).
    return np.arctan2(b * w, k - m * w * w)


def phase_lag_ratio(params: OneDofParams, w_rad_s, alpha, beta) -> np.ndarray:
    """Relative phase change ``|(angle Y_a - angle Y_u) / angle Y_u|`` (comfort bound of eq. 36).

    At ``w = 0`` returns the limit ``|B_a/K_a - B_h/K_h| / (B_h/K_h)``; with
    ``B_h = 0`` the unassisted phase is 0 below resonance and the ratio is
    ``inf`` wherever the assisted phase differs.

    Examples
    --------
    >>> float(phase_lag_ratio(TABLE2_PARAMS, 3.0, 1.0, 0.0))
    0.0
    """
    p = params
    w = np.asarray(w_rad_s, dtype=float)
    m, b, k = assisted_coefficients(p, alpha, beta)
    lag_u = _phase_lag(p.M_h_kg_m2, p.B_h_N_m_s_per_rad, p.K_h_N_m_per_rad, w)
    lag_a = _phase_lag(m, b, k, w)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs((lag_a - lag_u) / lag_u)
        # w -> 0: lag ~ (B/K) w, so the ratio tends to |B_a/K_a - B_h/K_h| / (B_h/K_h).
        tau_u = p.B_h_N_m_s_per_rad / p.K_h_N_m_per_rad
        limit = np.abs(b / k - tau_u) / tau_u
    ratio = np.where(w == 0.0, limit, ratio)
    # 0/0 where both lags vanish identically (B_h = 0 and the same phase).
    return np.where(np.isnan(ratio), np.where(np.isclose(lag_a, lag_u), 0.0, np.inf), ratio)


def assistance_ratio(params: OneDofParams, w_lo_rad_s: float, w_hi_rad_s: float, alpha, beta, n: int = 401) -> np.ndarray:
    """Assistance ratio ``A`` of eq. 37: the mean of ``PA`` over ``[w_lo, w_hi]``.

    Trapezoidal rule on ``n`` evenly spaced frequencies; ``alpha`` and ``beta``
    may be arrays (the result has their broadcast shape).

    Examples
    --------
    >>> float(assistance_ratio(TABLE2_PARAMS, 0.0, 10.0, 1.0, 0.0))
    0.0
    """
    if not (w_hi_rad_s > w_lo_rad_s >= 0):
        raise ValueError(f"need 0 <= w_lo < w_hi, got [{w_lo_rad_s}, {w_hi_rad_s}]")
    w = np.linspace(w_lo_rad_s, w_hi_rad_s, n)
    alpha = np.asarray(alpha, dtype=float)[..., None]
    beta = np.asarray(beta, dtype=float)[..., None]
    pa = pointwise_assistance(params, w, alpha, beta)
    return np.trapezoid(pa, w, axis=-1) / (w_hi_rad_s - w_lo_rad_s)


def alpha_max(params: OneDofParams) -> float:
    """Upper stability bound on ``alpha``: ``1 + K_h/K_s`` (``K_a > 0``)."""
    return 1.0 + params.K_h_N_m_per_rad / params.K_s_N_m_per_rad


def beta_max(params: OneDofParams, alpha):
    """Upper stability bound on ``beta``: ``min((B_h - B_s (alpha-1))/K_s, M_h/B_s)`` (``B_a, M_a > 0``)."""
    p = params
    alpha = np.asarray(alpha, dtype=float)
    bound = (p.B_h_N_m_s_per_rad - p.B_s_N_m_s_per_rad * (alpha - 1.0)) / p.K_s_N_m_per_rad
    if p.B_s_N_m_s_per_rad > 0:
        bound = np.minimum(bound, p.M_h_kg_m2 / p.B_s_N_m_s_per_rad)
    return bound


def stability_margins(params: OneDofParams, alpha, beta):
    """``(M_a, B_a, K_a)`` divided by ``(M_h, B_h or 1, K_h)``: all must be > 0.

    Positive coefficients are the Routh-Hurwitz condition of the second-order
    assisted admittance, and (the paper, after [31, 32]) also the condition of
    coupled stability with any undamped pure-mass or pure-spring environment.
    """
    p = params
    m, b, k = assisted_coefficients(p, alpha, beta)
    return m / p.M_h_kg_m2, b / max(p.B_h_N_m_s_per_rad, 1.0), k / p.K_h_N_m_per_rad

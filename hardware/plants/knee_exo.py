"""Human-exoskeleton knee in vertical swing, SEA driven (seed 000, eqs. 1-32, Tables 1-2).

Frame (digest 000.2): planar, x forward, y pointing down (gravity along +y);
``phi_i`` is the angle of link i from the x axis (1 thigh, 2 shank, 3 foot);
standing upright is ``phi1 = phi2 = pi/2``; the knee angle is
``phi_h = phi2 - phi1`` (positive: flexion, the knee moving forward). In
vertical swing the ankle stays on the hip's vertical, so ``phi1`` follows
``phi2`` (eqs. 26-28) and the knee equation (25, 29) is the whole dynamics::

    tau_h = gamma2 phi2_dd + h [phi1_dd cos(phi2-phi1) + phi1_d^2 sin(phi2-phi1)]
            - G cos(phi2) + B2 (phi2_d - phi1_d) + F_e dL_e/dphi2

with ``gamma2 = I_cg2 + m2 L_cg2^2 + m3 L2^2``, ``h = (m2 L_cg2 + m3 L2) L1``,
``G = (m2 L_cg2 + m3 L2) g`` and the SEA force of eq. 17,
``F_e = K_s (dL_e - x_m) + B_s (dL_e_dot - x_m_dot)``, ``dL_e`` of eq. 18.
The functions ``gamma2, psi2, lambda2`` of eq. 29 are not printed; this is
the digest's derivation from eqs. 21-28 (eq. 22 with the standard minus
sign), which reproduces the paper's linearisation (31)-(32) exactly
(:func:`linearise`, checked numerically in the tests). The foot's own
rotation and the ankle terms drop out (phi3 fixed), as eq. 32 implies.

Parameters are Table 1 (the combined human + exo values) with the thigh
masses un-swapped: ``M1^h = 10.1``, ``M1^e = 2.4`` kg (digest: only this
order reproduces the printed combined CoM 0.212 m and inertia 0.547 kg m^2).
The SEA attachments ``p1, q1, p2, q2`` are Table 1's ``a1^e, b1^e, a2^e,
b2^e`` (p along the link from the knee, q across it; the paper does not
define them, digest 000.2). ``B_s`` = 2.56 is printed in N m s/rad next to a
linear ``K_s`` in N/m; it is used here as N s/m.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cached_property

__all__ = [
    "KneeExoParams",
    "TABLE1",
    "TABLE1_PARTS",
    "TABLE2_ONE_DOF",
    "LinearKnee",
    "combine_segment",
    "thigh_angle",
    "phi2_from_knee_angle",
    "sea_length_change_m",
    "sea_lever_arm_m",
    "sea_force_N",
    "knee_torque_N_m",
    "knee_acceleration",
    "knee_state_from_angle",
    "linearise",
    "GRAVITY_M_PER_S2",
]

GRAVITY_M_PER_S2 = 9.81


@dataclass(frozen=True)
class KneeExoParams:
    """Combined (human + exo) segment values of Table 1, SI units."""

    L1_m: float = 0.441
    L2_m: float = 0.443
    Lcg1_m: float = 0.212
    Lcg2_m: float = 0.178
    Lcg3_m: float = 0.03
    m1_kg: float = 12.5
    m2_kg: float = 6.65
    m3_kg: float = 1.45
    I1_kg_m2: float = 0.547
    I2_kg_m2: float = 0.399
    I3_kg_m2: float = 0.025
    B1_N_m_s_per_rad: float = 3.75
    B2_N_m_s_per_rad: float = 1.55
    B3_N_m_s_per_rad: float = 0.3
    p1_m: float = 0.3
    q1_m: float = 0.05
    p2_m: float = 0.25
    q2_m: float = 0.05
    K_s_N_per_m: float = 8600.0
    B_s_N_s_per_m: float = 2.56
    g_m_per_s2: float = GRAVITY_M_PER_S2

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite")
            if value < 0 or (value == 0 and name.startswith(("L1", "L2", "m2", "I2", "K_s"))):
                raise ValueError(f"{name} must be positive, got {value}")

    # Cached: the simulator evaluates these some 10^4 times a second (the values are
    # computed once per parameter set, exactly as before).
    @cached_property
    def R(self) -> float:
        """``R = -L2/L1`` of eq. 26."""
        return -self.L2_m / self.L1_m

    @cached_property
    def L_e0_m(self) -> float:
        """SEA length standing upright (eq. 30)."""
        return math.hypot(self.p1_m + self.p2_m, self.q1_m - self.q2_m)

    @cached_property
    def _shank_terms(self) -> tuple[float, float, float]:
        # mc, h = mc L1 and gamma2 of the knee equation (_knee_terms).
        mc = self.m2_kg * self.Lcg2_m + self.m3_kg * self.L2_m
        return mc, mc * self.L1_m, self.I2_kg_m2 + self.m2_kg * self.Lcg2_m**2 + self.m3_kg * self.L2_m**2

    @cached_property
    def _sea_thigh_terms_m(self) -> tuple[float, float]:
        # The thigh's share of eq. 18's vector at phi1 = pi/2 (see _sea_vector).
        phi1 = math.pi / 2
        return (self.q1_m * math.sin(phi1) + self.p1_m * math.cos(phi1),
                -self.q1_m * math.cos(phi1) + self.p1_m * math.sin(phi1))


#: Table 1 of seed 000, combined values.
TABLE1 = KneeExoParams()

#: Table 1's human (h) and exo (e) parts per segment, thigh masses un-swapped.
TABLE1_PARTS = {
    "thigh": {"m_h": 10.1, "m_e": 2.4, "Lcg_h": 0.191, "Lcg_e": 0.294, "I_h": 0.503, "I_e": 0.023},
    "shank": {"m_h": 4.7, "m_e": 1.95, "Lcg_h": 0.192, "Lcg_e": 0.144, "I_h": 0.383, "I_e": 0.013},
}

#: Table 2 of seed 000 (the 1-DOF values of [30] used for the IAS/OFAC/fuzzy comparison).
TABLE2_ONE_DOF = {
    "I_h_kg_m2": 3.38, "B_h_N_m_s_per_rad": 3.5, "K_h_N_m_per_rad": 54.7,
    "I_e_kg_m2": 0.012, "B_e_N_m_s_per_rad": 0.345, "K_e_N_m_per_rad": 0.339,
    "K_s_N_m_per_rad": 1905.0, "B_s_N_m_s_per_rad": 9.47,
}


def combine_segment(m_h: float, m_e: float, Lcg_h: float, Lcg_e: float, I_h: float, I_e: float) -> tuple[float, float, float]:
    """Combined mass, CoM distance and CoM inertia of a human and an exo segment (parallel axes).

    Examples
    --------
    >>> m, c, i = combine_segment(**TABLE1_PARTS["thigh"])
    >>> round(m, 2), round(c, 3), round(i, 3)
    (12.5, 0.211, 0.547)
    """
    m = m_h + m_e
    c = (m_h * Lcg_h + m_e * Lcg_e) / m
    inertia = I_h + m_h * (Lcg_h - c) ** 2 + I_e + m_e * (Lcg_e - c) ** 2
    return m, c, inertia


def thigh_angle(phi2: float, p: KneeExoParams = TABLE1) -> tuple[float, float]:
    """``phi1`` of eq. 26 and ``dphi1/dphi2`` (eq. 27's factor) for a shank angle ``phi2``."""
    c = p.R * math.cos(phi2)
    if abs(c) >= 1.0:
        raise ValueError(f"shank angle {phi2:.4f} rad is out of reach of vertical swing")
    phi1 = math.acos(c)
    return phi1, p.R * math.sin(phi2) / math.sin(phi1)


def phi2_from_knee_angle(phi_h: float, p: KneeExoParams = TABLE1) -> float:
    """The shank angle ``phi2`` with ``phi2 - phi1(phi2) = phi_h`` (Newton, from the linear guess)."""
    phi2 = math.pi / 2 + phi_h * p.L1_m / (p.L1_m + p.L2_m)
    for _ in range(50):
        phi1, d1 = thigh_angle(phi2, p)
        f = phi2 - phi1 - phi_h
        phi2 -= f / (1.0 - d1)
        if abs(f) < 1e-14:
            break
    return phi2


def _sea_vector(phi_h: float, p: KneeExoParams) -> tuple[float, float]:
    # Eq. 18 depends only on phi2 - phi1: evaluate it at phi1 = pi/2 (the thigh's
    # terms are then constants, summed in the same order as written out in full).
    phi2 = math.pi / 2 + phi_h
    thigh_x, thigh_y = p._sea_thigh_terms_m
    c2, s2 = math.cos(phi2), math.sin(phi2)
    vx = thigh_x + p.p2_m * c2 - p.q2_m * s2
    vy = thigh_y + p.p2_m * s2 + p.q2_m * c2
    return vx, vy


def _sea_length_and_arm(phi_h: float, p: KneeExoParams) -> tuple[float, float]:
    """:func:`sea_length_change_m` and :func:`sea_lever_arm_m` from one evaluation of eq. 18."""
    vx, vy = _sea_vector(phi_h, p)
    phi2 = math.pi / 2 + phi_h
    c2, s2 = math.cos(phi2), math.sin(phi2)
    dvx = -p.p2_m * s2 - p.q2_m * c2
    dvy = p.p2_m * c2 - p.q2_m * s2
    length = math.hypot(vx, vy)
    return length - p.L_e0_m, (vx * dvx + vy * dvy) / length


def sea_length_change_m(phi_h: float, p: KneeExoParams = TABLE1) -> float:
    """``Delta L_e`` of eq. 18 at knee angle ``phi_h``.

    Examples
    --------
    >>> sea_length_change_m(0.0)
    0.0
    """
    vx, vy = _sea_vector(phi_h, p)
    return math.hypot(vx, vy) - p.L_e0_m


def sea_lever_arm_m(phi_h: float, p: KneeExoParams = TABLE1) -> float:
    """``d Delta L_e / d phi_h`` (= ``dL_e/dphi2`` at fixed ``phi1``); ``rho`` of eq. 30 at 0.

    Examples
    --------
    >>> round(sea_lever_arm_m(0.0), 6)
    -0.05
    """
    vx, vy = _sea_vector(phi_h, p)
    phi2 = math.pi / 2 + phi_h
    dvx = -p.p2_m * math.sin(phi2) - p.q2_m * math.cos(phi2)
    dvy = p.p2_m * math.cos(phi2) - p.q2_m * math.sin(phi2)
    return (vx * dvx + vy * dvy) / math.hypot(vx, vy)


def sea_force_N(dL_m: float, dL_rate_m_s: float, x_m: float, x_m_rate_m_s: float, p: KneeExoParams = TABLE1) -> float:
    """SEA force of eq. 17 (positive: the spring is stretched)."""
    return p.K_s_N_per_m * (dL_m - x_m) + p.B_s_N_s_per_m * (dL_rate_m_s - x_m_rate_m_s)


def _knee_terms(phi2: float, phi2_d: float, p: KneeExoParams, thigh: tuple[float, float] | None = None):
    """Effective inertia on phi2_dd and the velocity/gravity/damping terms of the knee equation
    (``thigh``: :func:`thigh_angle` of ``phi2`` if the caller has it)."""
    phi1, c_a = thigh_angle(phi2, p) if thigh is None else thigh
    phi1_d = c_a * phi2_d
    c_b = (p.R * phi2_d * phi2_d * math.cos(phi2) - phi1_d * phi1_d * math.cos(phi1)) / math.sin(phi1)  # eq. 28
    rel = phi2 - phi1
    mc, h, gamma2 = p._shank_terms
    inertia = gamma2 + h * c_a * math.cos(rel)
    rest = (
        h * (c_b * math.cos(rel) + phi1_d * phi1_d * math.sin(rel))
        - mc * p.g_m_per_s2 * math.cos(phi2)
        + p.B2_N_m_s_per_rad * (phi2_d - phi1_d)
    )
    return inertia, rest, phi1, phi1_d


def knee_state_from_angle(phi_h: float, phi_h_d: float, phi_h_dd: float, p: KneeExoParams = TABLE1) -> tuple[float, float, float]:
    """``(phi2, phi2_d, phi2_dd)`` for a knee-angle trajectory point (inverts eqs. 26-28)."""
    phi2 = phi2_from_knee_angle(phi_h, p)
    phi1, c_a = thigh_angle(phi2, p)
    j = 1.0 - c_a
    phi2_d = phi_h_d / j
    phi1_d = c_a * phi2_d
    c_b = (p.R * phi2_d * phi2_d * math.cos(phi2) - phi1_d * phi1_d * math.cos(phi1)) / math.sin(phi1)
    # phi_h_dd = phi2_dd - phi1_dd = (1 - c_a) phi2_dd - c_b.
    return phi2, phi2_d, (phi_h_dd + c_b) / j


def knee_torque_N_m(
    phi_h: float, phi_h_d: float, phi_h_dd: float, x_m: float | None = None, x_m_rate: float | None = None,
    p: KneeExoParams = TABLE1,
) -> float:
    """Inverse dynamics: the net muscle torque ``tau_h`` for a knee trajectory point and motor input.

    ``x_m = None`` is the unassisted case: the motor follows the SEA so the
    spring never deflects (``x_m = Delta L_e``, digest 000.5).

    Examples
    --------
    >>> abs(knee_torque_N_m(0.0, 0.0, 0.0)) < 1e-12  # upright, at rest: no torque needed
    True
    >>> round(knee_torque_N_m(0.5, 0.0, 0.0), 3)  # holding 0.5 rad of flexion against gravity
    4.422
    """
    phi2, phi2_d, phi2_dd = knee_state_from_angle(phi_h, phi_h_d, phi_h_dd, p)
    inertia, rest, _, _ = _knee_terms(phi2, phi2_d, p)
    arm = sea_lever_arm_m(phi_h, p)
    force = 0.0
    if x_m is not None:
        force = sea_force_N(sea_length_change_m(phi_h, p), arm * phi_h_d, x_m, x_m_rate or 0.0, p)
    return inertia * phi2_dd + rest + force * arm


def knee_acceleration(
    phi2: float, phi2_d: float, tau_h_N_m: float, x_m: float, x_m_rate: float, p: KneeExoParams = TABLE1,
    thigh: tuple[float, float] | None = None,
) -> tuple[float, float]:
    """Forward dynamics: ``(phi2_dd, F_e)`` for the muscle torque and the motor input
    (``thigh``: :func:`thigh_angle` of ``phi2`` if the caller has it)."""
    inertia, rest, phi1, phi1_d = _knee_terms(phi2, phi2_d, p, thigh)
    phi_h = phi2 - phi1
    dL, arm = _sea_length_and_arm(phi_h, p)
    force = sea_force_N(dL, arm * (phi2_d - phi1_d), x_m, x_m_rate, p)
    return (tau_h_N_m - rest - force * arm) / inertia, force


@dataclass(frozen=True)
class LinearKnee:
    """Eq. 31-32: the knee linearised about standing upright, in the knee angle ``phi_h``."""

    gamma_kg_m2: float
    psi_N_m_s_per_rad: float
    lambda_N_m_per_rad: float
    rho_m_per_rad: float
    L_e0_m: float
    K_s_N_m_per_rad: float
    B_s_N_m_s_per_rad: float


def linearise(p: KneeExoParams = TABLE1) -> LinearKnee:
    """Eq. 32's coefficients and the SEA seen at the knee (``rho^2 K_s``, ``rho^2 B_s``).

    Examples
    --------
    >>> lin = linearise()
    >>> round(lin.gamma_kg_m2, 4), round(lin.lambda_N_m_per_rad, 2), round(lin.K_s_N_m_per_rad, 1)
    (0.0426, 8.94, 21.5)
    """
    ratio = p.L1_m / (p.L1_m + p.L2_m)
    gamma = (p.I2_kg_m2 + p.m2_kg * p.Lcg2_m**2 - p.m2_kg * p.L2_m * p.Lcg2_m) * ratio
    lam = (p.m2_kg * p.Lcg2_m + p.m3_kg * p.L2_m) * p.g_m_per_s2 * ratio
    rho = -(p.p1_m * p.q2_m + p.p2_m * p.q1_m) / p.L_e0_m
    return LinearKnee(gamma, p.B2_N_m_s_per_rad, lam, rho, p.L_e0_m, rho * rho * p.K_s_N_per_m, rho * rho * p.B_s_N_s_per_m)

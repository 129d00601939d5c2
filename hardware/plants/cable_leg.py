"""The 2-DOF sagittal leg and its 4-cable robot of seed 001 (eqs. 1-9, 17-20, 43; Tables 2-3).

Pure functions in SI units, no I/O. Conventions (the paper's Fig. 2 is missing;
these are the digest's inferred ones, which reproduce the paper's qualitative
statements, e.g. "cable 4 pulls the shank and, implicitly, the thigh forward"):

* origin at the hip, x anterior, y up;
* theta1 is the absolute thigh angle, theta2 the relative knee angle, both
  measured from the downward vertical and positive backwards, so theta1 < 0 is
  hip flexion and theta2 > 0 knee flexion; theta3 = theta1 + theta2 (eq. 20);
* limb direction e(phi) = (-sin phi, -cos phi), posterior normal
  n(phi) = (-cos phi, sin phi);
* cables 1-2 on the thigh at ``d_i l1 e(theta1) + w_i n(theta1)``, cables 3-4
  on the shank at ``l1 e(theta1) + d_i l2 e(theta3) + w_i n(theta3)``; d_i is a
  fraction of the link length and w_i an offset in metres (positive behind);
* B_ji = u_i . dA_i/dtheta_j (eq. 9 read as the generalised force of a
  tension along the unit vector u_i from the attachment A_i to the anchor P_i,
  i.e. -dl_i/dtheta_j; read literally eq. 9 has the opposite sign).

The mass matrix uses ``2 m2 c2 l1 l2 cos(theta2)`` in M11 (the double-pendulum
form that the printed C' implies; eq. 3 prints the factor 1, see the digest).

The innate joint torques tau_m (Fig. 3 is missing) are modelled with the
structure of eq. 19: stiffness torques that are zero inside the pain-free
range of motion and grow quadratically beyond its thresholds, damping that
grows the same way, and a posterior-tissue (hamstring) term in theta3. The
thresholds are chosen so that, as in Fig. 7, the reference motion of eq. 43
only reaches the knee's threshold (a stiff, painful knee near full extension),
never the hip's.

Examples
--------
>>> import numpy as np
>>> B = cable_jacobian(np.zeros(2))
>>> B.shape
(2, 4)
>>> bool(B[1, 3] < 0)   # cable 4 is the only cable with knee-extension torque at rest
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

__all__ = [
    "GRAVITY_M_PER_S2",
    "LegParameters",
    "CableGeometry",
    "InnateTorqueModel",
    "ReferenceMotion",
    "TABLE2_PATIENT",
    "TABLE3_CABLES",
    "GeometryError",
    "mass_matrix",
    "coriolis_matrix",
    "gravity_torque",
    "attachment_points",
    "anchor_points",
    "joint_positions",
    "cable_jacobian",
    "cable_lengths",
    "innate_torque",
    "inverse_dynamics",
    "check_cable_geometry",
    "leg_terms",
    "cable_scene",
]

GRAVITY_M_PER_S2 = 9.81


class GeometryError(ValueError):
    """A cable geometry the robot cannot work with (singular Jacobian, zero-length cable...)."""


def _check_finite(obj) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if isinstance(v, (int, float)) and not math.isfinite(v):
                raise ValueError(f"{type(obj).__name__}.{f.name} must be finite, got {v!r}")


@dataclass(frozen=True)
class LegParameters:
    """The patient's leg, Table 2 of seed 001 (defaults).

    Parameters
    ----------
    m1_kg, m2_kg : float
        Thigh and shank masses.
    l1_m, l2_m : float
        Thigh and shank lengths.
    R1, R2 : float
        Dimensionless radii of gyration: the inertia about the centre of mass is
        ``m_i (R_i l_i)**2``.
    c1, c2 : float
        Dimensionless centre-of-mass positions from the proximal joint.
    K1_Nm_per_rad, K2_Nm_per_rad : float
        Joint torsional springs (Table 2 prints the unit N.m).
    C1_Nms_per_rad, C2_Nms_per_rad : float
        Joint dampers (Table 2 prints N.m.s).
    """

    m1_kg: float = 6.8
    m2_kg: float = 3.6
    l1_m: float = 0.472
    l2_m: float = 0.466
    R1: float = 0.28
    R2: float = 0.26
    c1: float = 0.4
    c2: float = 0.45
    K1_Nm_per_rad: float = 1.0
    K2_Nm_per_rad: float = 1.0
    C1_Nms_per_rad: float = 0.2
    C2_Nms_per_rad: float = 0.2
    gravity_m_per_s2: float = GRAVITY_M_PER_S2

    def __post_init__(self) -> None:
        _check_finite(self)
        for name in ("m1_kg", "m2_kg", "l1_m", "l2_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"leg parameter {name} must be positive, got {getattr(self, name)!r}")
        for name in ("R1", "R2", "c1", "c2", "K1_Nm_per_rad", "K2_Nm_per_rad", "C1_Nms_per_rad", "C2_Nms_per_rad"):
            if getattr(self, name) < 0:
                raise ValueError(f"leg parameter {name} must be >= 0, got {getattr(self, name)!r}")

    def scaled(self, factors: dict[str, float]) -> "LegParameters":
        """A copy with some parameters multiplied by factors (model uncertainty)."""
        return replace(self, **{k: getattr(self, k) * v for k, v in factors.items()})


@dataclass(frozen=True)
class CableGeometry:
    """Cable anchors and attachments, Table 3 of seed 001 (defaults).

    Parameters
    ----------
    anchors_m : tuple of 4 (x, y)
        Fixed anchor points P_i in the hip frame.
    d : tuple of 4 floats
        Attachment distance from the proximal joint as a fraction of the link
        (cables 1-2 on the thigh, 3-4 on the shank).
    w_m : tuple of 4 floats
        Offset of the attachment from the limb axis, positive behind the limb.
    """

    anchors_m: tuple[tuple[float, float], ...] = ((0.1, 2.0), (-1.0, -2.0), (0.4, 2.0), (1.0, -2.0))
    d: tuple[float, ...] = (0.333, 0.667, 0.333, 0.667)
    w_m: tuple[float, ...] = (0.1, -0.1, 0.1, -0.1)

    def __post_init__(self) -> None:
        if len(self.anchors_m) != 4 or any(len(p) != 2 for p in self.anchors_m):
            raise ValueError("anchors_m must hold 4 (x, y) points")
        if len(self.d) != 4 or len(self.w_m) != 4:
            raise ValueError("d and w_m must hold 4 values each")
        flat = [v for p in self.anchors_m for v in p] + list(self.d) + list(self.w_m)
        if not all(math.isfinite(v) for v in flat):
            raise ValueError("cable geometry must be finite")
        # Stored as plain floats so the hot loops never see numpy scalars.
        object.__setattr__(self, "anchors_m", tuple((float(x), float(y)) for x, y in self.anchors_m))
        object.__setattr__(self, "d", tuple(float(v) for v in self.d))
        object.__setattr__(self, "w_m", tuple(float(v) for v in self.w_m))


@dataclass(frozen=True)
class InnateTorqueModel:
    """Innate joint torques tau_m with the structure of eq. 19 (the "true" patient).

    Fig. 3 of the paper (the phi functions) is missing, so the shapes are chosen:
    a stiffness torque that is zero inside the range ``[lo, hi]`` and grows as
    ``k * excess**2`` beyond it, pushing back into the range; a damping
    coefficient that grows as ``b * excess**2``; a posterior-tissue (hamstring)
    torque in theta3 = theta1 + theta2 below ``theta3_lo`` that extends the hip
    and flexes the knee (phi_2 of eq. 19). phi_5 is zero.

    Defaults: hip pain-free range -100 deg .. +15 deg (the reference motion of
    eq. 43 reaches -60 deg, so the hip term stays zero, as Fig. 7 shows); knee
    range 12 deg .. 130 deg (a stiff knee near full extension: the reference
    returns to 0 deg every cycle, so the knee term is non-zero near the
    threshold, as Fig. 7 shows); hamstrings taut below theta3 = -75 deg.
    With k = 60 N m/rad^2 the knee torque at 0 deg is 2.6 N m.
    """

    hip_range_rad: tuple[float, float] = (math.radians(-100.0), math.radians(15.0))
    knee_range_rad: tuple[float, float] = (math.radians(12.0), math.radians(130.0))
    theta3_lo_rad: float = math.radians(-75.0)
    hip_stiffness_Nm_per_rad2: float = 60.0
    knee_stiffness_Nm_per_rad2: float = 60.0
    tissue_stiffness_Nm_per_rad2: float = 30.0
    # Share of the hamstring torque that reaches the knee (its moment arm ratio).
    tissue_knee_share: float = 0.6
    hip_damping_Nms_per_rad3: float = 8.0
    knee_damping_Nms_per_rad3: float = 8.0
    tissue_damping_Nms_per_rad3: float = 4.0

    def __post_init__(self) -> None:
        _check_finite(self)
        for name in ("hip_range_rad", "knee_range_rad"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name} must have lo < hi, got {getattr(self, name)!r}")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name.endswith(("rad2", "rad3", "share")) and v < 0:
                raise ValueError(f"{f.name} must be >= 0, got {v!r}")


@dataclass(frozen=True)
class ReferenceMotion:
    """The pre-designed motion of eq. 43 (defaults), radians.

    ``theta1_r = s1 * hip_amplitude (1 - cos(2 pi t / period))`` and the same for
    the knee; the paper has hip_amplitude = -pi/6, knee_amplitude = pi/8, period
    2 s and s1 = s2 = 1. ``hip_scales`` and ``knee_scales`` give s1, s2 per cycle
    (cycled); every cycle starts and ends at rest, so a schedule of scales is a
    smooth manoeuvre that visits many (hip, knee) combinations (the calibration
    manoeuvre uses one).

    Examples
    --------
    >>> r = ReferenceMotion()
    >>> [round(v, 4) for v in r.at(1.0)[0]]
    [-1.0472, 0.7854]
    >>> [round(v, 4) for v in ReferenceMotion(knee_scales=(1.0, 0.5)).at(3.0)[0]]
    [-1.0472, 0.3927]
    """

    hip_amplitude_rad: float = -math.pi / 6.0
    knee_amplitude_rad: float = math.pi / 8.0
    period_s: float = 2.0
    hip_scales: tuple[float, ...] = (1.0,)
    knee_scales: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        _check_finite(self)
        if self.period_s <= 0:
            raise ValueError(f"period_s must be positive, got {self.period_s!r}")
        if not self.hip_scales or not self.knee_scales:
            raise ValueError("hip_scales and knee_scales need at least one value")
        object.__setattr__(self, "hip_scales", tuple(float(v) for v in self.hip_scales))
        object.__setattr__(self, "knee_scales", tuple(float(v) for v in self.knee_scales))

    def at(self, t_s: float) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(theta_r, omega_r, omega_dot_r) at ``t_s``, each a (hip, knee) pair."""
        w = 2.0 * math.pi / self.period_s
        c, s = math.cos(w * t_s), math.sin(w * t_s)
        cycle = int(math.floor(t_s / self.period_s)) if t_s > 0 else 0
        a1 = self.hip_amplitude_rad * self.hip_scales[cycle % len(self.hip_scales)]
        a2 = self.knee_amplitude_rad * self.knee_scales[cycle % len(self.knee_scales)]
        return ((a1 * (1.0 - c), a2 * (1.0 - c)), (a1 * w * s, a2 * w * s), (a1 * w * w * c, a2 * w * w * c))

    def angle_range_rad(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(min, max) of the hip and the knee reference angles."""
        h = [2.0 * self.hip_amplitude_rad * v for v in self.hip_scales]
        k = [2.0 * self.knee_amplitude_rad * v for v in self.knee_scales]
        return (min(0.0, *h), max(0.0, *h)), (min(0.0, *k), max(0.0, *k))


TABLE2_PATIENT = LegParameters()
TABLE3_CABLES = CableGeometry()


# -- fast scalar kernels (plain floats; the simulator and the controller use them) ----------


def leg_terms(p: LegParameters, t1: float, t2: float, w1: float, w2: float):
    """M (eq. 3), C' omega (eq. 8) and g (eq. 6) as plain floats.

    Returns ``(M11, M12, M22, cw1, cw2, g1, g2)`` where ``cw = C'(theta, omega) omega``.
    """
    l1, l2, m1, m2 = p.l1_m, p.l2_m, p.m1_kg, p.m2_kg
    m3 = m2 * (p.c2 * p.c2 + p.R2 * p.R2) * l2 * l2
    h = m2 * p.c2 * l1 * l2
    c2, s2 = math.cos(t2), math.sin(t2)
    m11 = m3 + (m1 * p.c1 * p.c1 + m2 + m1 * p.R1 * p.R1) * l1 * l1 + 2.0 * h * c2
    m12 = m3 + h * c2
    hs = h * s2
    cw1 = -2.0 * hs * w2 * w1 - hs * w2 * w2
    cw2 = hs * w1 * w1
    g = p.gravity_m_per_s2
    s3 = math.sin(t1 + t2)
    g2 = m2 * g * p.c2 * l2 * s3
    g1 = (m1 * p.c1 + m2) * g * l1 * math.sin(t1) + g2
    return m11, m12, m3, cw1, cw2, g1, g2


def _jacobian_into(geo: CableGeometry, p: LegParameters, t1: float, t2: float, out: list) -> None:
    # out: flat list [B11, B12, B13, B14, B21, B22, B23, B24]; no allocation besides floats.
    l1, l2 = p.l1_m, p.l2_m
    t3 = t1 + t2
    s1, c1 = math.sin(t1), math.cos(t1)
    s3, c3 = math.sin(t3), math.cos(t3)
    kx, ky = -l1 * s1, -l1 * c1  # knee position
    for i in range(4):
        d, w = geo.d[i], geo.w_m[i]
        px, py = geo.anchors_m[i]
        if i < 2:
            ax = -d * l1 * s1 - w * c1
            ay = -d * l1 * c1 + w * s1
            # dA/dtheta1; the thigh cables do not depend on theta2.
            d1x = -d * l1 * c1 + w * s1
            d1y = d * l1 * s1 + w * c1
            d2x = d2y = 0.0
        else:
            ax = kx - d * l2 * s3 - w * c3
            ay = ky - d * l2 * c3 + w * s3
            d2x = -d * l2 * c3 + w * s3
            d2y = d * l2 * s3 + w * c3
            d1x = -l1 * c1 + d2x
            d1y = l1 * s1 + d2y
        ux, uy = px - ax, py - ay
        n = math.hypot(ux, uy)
        if n < 1e-9:
            raise GeometryError(f"cable {i + 1} has zero length (attachment on its anchor)")
        ux, uy = ux / n, uy / n
        out[i] = ux * d1x + uy * d1y
        out[4 + i] = ux * d2x + uy * d2y


def _phi(model: InnateTorqueModel, t1: float, t2: float, w1: float, w2: float) -> tuple[float, float]:
    lo1, hi1 = model.hip_range_rad
    lo2, hi2 = model.knee_range_rad
    t3, w3 = t1 + t2, w1 + w2
    e1 = lo1 - t1 if t1 < lo1 else (hi1 - t1 if t1 > hi1 else 0.0)  # signed excess, into the range
    e2 = lo2 - t2 if t2 < lo2 else (hi2 - t2 if t2 > hi2 else 0.0)
    e3 = model.theta3_lo_rad - t3 if t3 < model.theta3_lo_rad else 0.0
    sq1, sq2, sq3 = e1 * abs(e1), e2 * abs(e2), e3 * e3
    tissue = model.tissue_stiffness_Nm_per_rad2 * sq3 - model.tissue_damping_Nms_per_rad3 * sq3 * w3
    phi1 = (
        model.hip_stiffness_Nm_per_rad2 * sq1
        + tissue
        - model.hip_damping_Nms_per_rad3 * e1 * e1 * w1
    )
    phi2 = (
        model.knee_stiffness_Nm_per_rad2 * sq2
        + model.tissue_knee_share * tissue
        - model.knee_damping_Nms_per_rad3 * e2 * e2 * w2
    )
    return phi1, phi2


# -- public numpy API ---------------------------------------------------------------------


def mass_matrix(theta, leg: LegParameters = TABLE2_PATIENT) -> np.ndarray:
    """Inertia matrix M of eq. 3 (with the factor 2 in M11), kg m^2."""
    t = np.asarray(theta, dtype=float)
    m11, m12, m22, *_ = leg_terms(leg, float(t[0]), float(t[1]), 0.0, 0.0)
    return np.array([[m11, m12], [m12, m22]])


def coriolis_matrix(theta, omega, leg: LegParameters = TABLE2_PATIENT) -> np.ndarray:
    """C' of eq. 8 (Coriolis and centrifugal), N m s/rad."""
    t, w = np.asarray(theta, dtype=float), np.asarray(omega, dtype=float)
    hs = leg.m2_kg * leg.c2 * leg.l1_m * leg.l2_m * math.sin(float(t[1]))
    return np.array([[-2.0 * hs * w[1], -hs * w[1]], [hs * w[0], 0.0]])


def gravity_torque(theta, leg: LegParameters = TABLE2_PATIENT) -> np.ndarray:
    """g of eq. 6, N m."""
    t = np.asarray(theta, dtype=float)
    *_, g1, g2 = leg_terms(leg, float(t[0]), float(t[1]), 0.0, 0.0)
    return np.array([g1, g2])


def anchor_points(cables: CableGeometry = TABLE3_CABLES) -> np.ndarray:
    """The fixed anchors P_i, shape (4, 2), metres in the hip frame."""
    return np.array(cables.anchors_m, dtype=float)


def joint_positions(theta, leg: LegParameters = TABLE2_PATIENT) -> np.ndarray:
    """Hip, knee and ankle positions, shape (3, 2), metres (for drawing the leg)."""
    t1, t2 = (float(v) for v in np.asarray(theta, dtype=float))
    knee = (-leg.l1_m * math.sin(t1), -leg.l1_m * math.cos(t1))
    ankle = (knee[0] - leg.l2_m * math.sin(t1 + t2), knee[1] - leg.l2_m * math.cos(t1 + t2))
    return np.array([(0.0, 0.0), knee, ankle])


def attachment_points(theta, leg: LegParameters = TABLE2_PATIENT, cables: CableGeometry = TABLE3_CABLES) -> np.ndarray:
    """Cable attachment points A_i on the leg at joint angles ``theta``, shape (4, 2), metres.

    Examples
    --------
    >>> attachment_points([0.0, 0.0]).round(3).tolist()[3]
    [0.1, -0.783]
    """
    t1, t2 = (float(v) for v in np.asarray(theta, dtype=float))
    t3 = t1 + t2
    out = np.empty((4, 2))
    kx, ky = -leg.l1_m * math.sin(t1), -leg.l1_m * math.cos(t1)
    for i in range(4):
        d, w = cables.d[i], cables.w_m[i]
        if i < 2:
            out[i] = (-d * leg.l1_m * math.sin(t1) - w * math.cos(t1), -d * leg.l1_m * math.cos(t1) + w * math.sin(t1))
        else:
            out[i] = (kx - d * leg.l2_m * math.sin(t3) - w * math.cos(t3), ky - d * leg.l2_m * math.cos(t3) + w * math.sin(t3))
    return out


def cable_lengths(theta, leg: LegParameters = TABLE2_PATIENT, cables: CableGeometry = TABLE3_CABLES) -> np.ndarray:
    """|P_i - A_i| for the 4 cables, metres."""
    return np.linalg.norm(anchor_points(cables) - attachment_points(theta, leg, cables), axis=1)


def cable_scene(theta, leg: LegParameters = TABLE2_PATIENT, cables: CableGeometry = TABLE3_CABLES) -> dict:
    """Everything a drawing of the robot needs at joint angles ``theta`` (metres, hip frame, x anterior, y up).

    Returns
    -------
    dict
        ``joints`` (hip, knee, ankle), ``anchors`` (P_1..P_4), ``attachments``
        (A_1..A_4) as lists of [x, y], and ``cable_lengths_m``; JSON-ready.

    Examples
    --------
    >>> s = cable_scene([0.0, 0.0])
    >>> round(s["joints"][2][1], 3), len(s["anchors"]), len(s["attachments"])   # the ankle hangs 0.938 m below the hip
    (-0.938, 4, 4)
    """
    att = attachment_points(theta, leg, cables)
    anc = anchor_points(cables)
    return {
        "joints": joint_positions(theta, leg).tolist(),
        "anchors": anc.tolist(),
        "attachments": att.tolist(),
        "cable_lengths_m": np.linalg.norm(anc - att, axis=1).tolist(),
    }


def cable_jacobian(theta, leg: LegParameters = TABLE2_PATIENT, cables: CableGeometry = TABLE3_CABLES) -> np.ndarray:
    """B of eq. 9 (joint torques per unit cable tension), shape (2, 4), N m/N.

    ``B[j, i] = u_i . dA_i/dtheta_j = -d|P_i - A_i|/dtheta_j``.

    Raises
    ------
    GeometryError
        If a cable has zero length.
    """
    t = np.asarray(theta, dtype=float)
    out = [0.0] * 8
    _jacobian_into(cables, leg, float(t[0]), float(t[1]), out)
    return np.array(out).reshape(2, 4)


def innate_torque(theta, omega, model: InnateTorqueModel | None = None) -> np.ndarray:
    """tau_m = (phi_1, phi_2) of eq. 19 for the model, N m."""
    t, w = np.asarray(theta, dtype=float), np.asarray(omega, dtype=float)
    return np.array(_phi(model or InnateTorqueModel(), float(t[0]), float(t[1]), float(w[0]), float(w[1])))


def inverse_dynamics(theta, omega, omega_dot, leg: LegParameters = TABLE2_PATIENT) -> np.ndarray:
    """Joint torque that produces the motion: ``M omega_dot + (C' + C'') omega + K theta + g`` (eq. 1), N m."""
    t1, t2 = (float(v) for v in theta)
    w1, w2 = (float(v) for v in omega)
    a1, a2 = (float(v) for v in omega_dot)
    m11, m12, m22, cw1, cw2, g1, g2 = leg_terms(leg, t1, t2, w1, w2)
    return np.array(
        [
            m11 * a1 + m12 * a2 + cw1 + leg.C1_Nms_per_rad * w1 + leg.K1_Nm_per_rad * t1 + g1,
            m12 * a1 + m22 * a2 + cw2 + leg.C2_Nms_per_rad * w2 + leg.K2_Nm_per_rad * t2 + g2,
        ]
    )


def check_cable_geometry(
    cables: CableGeometry,
    leg: LegParameters,
    poses_rad,
    min_singular_value_m: float = 1e-3,
) -> float:
    """Reject a cable geometry that cannot produce both joint torques at some pose.

    Parameters
    ----------
    cables, leg
        The geometry and the leg it is attached to.
    poses_rad : array_like, shape (n, 2)
        Joint angles the motion will visit (e.g. a sampled range of motion).
    min_singular_value_m : float
        Smallest accepted singular value of B (N m per N): below it the 4
        cables cannot produce some torque direction without huge forces.

    Returns
    -------
    float
        The smallest singular value of B over the poses.

    Raises
    ------
    GeometryError
        Singular (or nearly singular) B at some pose, or a zero-length cable.

    Examples
    --------
    >>> round(check_cable_geometry(TABLE3_CABLES, TABLE2_PATIENT, [[0.0, 0.0], [-1.0, 0.8]]), 3) > 0.05
    True
    """
    poses = np.atleast_2d(np.asarray(poses_rad, dtype=float))
    worst = math.inf
    for pose in poses:
        s = np.linalg.svd(cable_jacobian(pose, leg, cables), compute_uv=False)
        if s[-1] < min_singular_value_m:
            raise GeometryError(
                f"singular cable geometry: the cable Jacobian B has rank < 2 at theta = "
                f"({math.degrees(pose[0]):.1f}, {math.degrees(pose[1]):.1f}) deg "
                f"(smallest singular value {s[-1]:.2e} N m/N < {min_singular_value_m:g})"
            )
        worst = min(worst, float(s[-1]))
    return worst



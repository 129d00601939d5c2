"""The 3-DOF leg of seed 003 (thigh, shank, foot) pushed vertically at the sole.

Pure functions, SI units, angles in radians unless a name says ``deg``.

Conventions (``003_3819591f1792dd56.txt``, digest section 003.2; the paper
prints neither M, C, G nor A, B, so they are derived here):

* The hip is a fixed pin.  ``q = (theta1, theta2, theta3)``: thigh angle and the
  relative knee and ankle angles (Table 1).  Absolute segment angles are
  ``phi = L q`` with ``L`` the lower-triangular matrix of ones, measured from
  the forward horizontal towards downward, so that eq. 4,
  ``y = l1 sin(phi1) + l2 sin(phi2) + l3 sin(phi3)``, is the depth of the
  sole's contact point below the hip (standing: (90, 0, -90) deg, y = l1 + l2).
* Segment i has mass m_i with its centre of mass at ``com_ratio_i * l_i`` from
  its proximal joint, and inertia J_i about that centre of mass.
* Joint springs K_i and dampers C_i act on the relative angles.  The springs'
  rest angles are chosen so that, with gravity (and an optional static
  preload), the Table 1 pose is the static equilibrium: muscle tone holds the
  pose.  The rest angles only move the equilibrium, never A or B.
* The actuator force F acts vertically on the contact point, positive upward.
  Its joint torques are ``tau = -J(q)^T F`` with ``J = dy/dq`` (eq. 3's
  ``J^-1`` of a 1 x 3 Jacobian is undefined; eq. 7's ``-M^-1 J^T`` is the
  intended mapping).
* The output is the contact point's vertical displacement from the
  equilibrium, positive upward: ``d = -(y(q) - y(q_eq))``.

Equations of motion (Lagrange).  With ``a_ij`` the lever of CoM i on absolute
angle j (``l_j`` for j < i, ``r_i l_i`` for j = i, 0 for j > i),
``h_jk = sum_i m_i a_ij a_ik + J_j delta_jk`` and ``b_j = sum_i m_i a_ij``, the
kinetic energy is ``1/2 phidot^T H(phi) phidot`` with
``H_jk = h_jk cos(phi_j - phi_k)``, and::

    L^T [H(phi) L qdd + (h_jk sin(phi_j - phi_k)) phidot^2]
        = -C qd - K (q - q_rest) + L^T (g b cos(phi) - F l cos(phi))      (eq. 2)

The linearisation at a pose with zero velocity (eqs. 8-11) is::

    M0 dqdd + C dqd + (K + L^T diag(g b sin(phi0) - F0 l sin(phi0)) L) dq = -J0^T dF

and eq. 13's output row is ``J0 = (l cos(phi0))^T L``; the displacement
(upward) is ``-J0 dq``.  Eq. 12's sign is corrected: setting Xdot = 0 in (8)
gives ``X_eq = X0 - A^-1 f(X0)``.  Eq. 14 is the usual ZOH discretisation,
computed with an augmented matrix exponential (no ``A^-1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.linalg import expm

__all__ = [
    "GRAVITY_M_PER_S2",
    "PARAMETER_NAMES",
    "LegGeometry",
    "LegParameters",
    "LinearLeg",
    "FootImpedance",
    "TABLE1_CONFIGURATIONS_DEG",
    "TABLE2_GEOMETRY",
    "TABLE3_NOMINAL",
    "TABLE3_IDENTIFIED",
    "TABLE4_SUBJECTS",
    "TABLE8_GEOMETRIC_INERTIA",
    "WINTER_RADIUS_OF_GYRATION",
    "configuration_angles_rad",
    "segment_angles",
    "foot_position",
    "foot_jacobian",
    "mass_matrix",
    "rest_angles_for_pose",
    "static_equilibrium",
    "LegDynamics",
    "accelerations",
    "exponential_integrator_matrices",
    "state_derivative",
    "linearize",
    "linearize_numerically",
    "equilibrium_estimate",
    "discretize_zoh",
    "geometric_inertia_estimate",
    "foot_model_matrices",
    "simulate_nonlinear",
    "lti_state_filter",
    "equivalent_foot_impedance",
]

GRAVITY_M_PER_S2 = 9.81

#: The 9 unknowns of the identification, in this order (K in N m/rad,
#: C in N m s/rad, J in kg m^2).
PARAMETER_NAMES = ("K1", "K2", "K3", "C1", "C2", "C3", "J1", "J2", "J3")

# phi = L q: absolute segment angles from the relative joint angles.
_L = np.tril(np.ones((3, 3)))

#: Table 1: joint angles (theta1, theta2, theta3) in degrees of the four walking configurations.
TABLE1_CONFIGURATIONS_DEG = {
    1: (110.0, 5.0, -100.0),
    2: (90.0, 50.0, -90.0),
    3: (100.0, 5.0, -110.0),
    4: (75.0, 10.0, -82.0),
}

#: Winter (2009, Table 4.1) radius of gyration about the centre of mass / segment length.
WINTER_RADIUS_OF_GYRATION = {"thigh": 0.323, "shank": 0.302, "foot": 0.475}


def configuration_angles_rad(configuration: int) -> np.ndarray:
    """The joint angles of a Table 1 configuration (1-4), in radians.

    Examples
    --------
    >>> np.round(np.degrees(configuration_angles_rad(2)), 6).tolist()
    [90.0, 50.0, -90.0]
    """
    if configuration not in TABLE1_CONFIGURATIONS_DEG:
        raise ValueError(f"configuration must be one of 1-4 (Table 1), got {configuration!r}")
    return np.radians(np.array(TABLE1_CONFIGURATIONS_DEG[configuration]))


@dataclass(frozen=True)
class LegGeometry:
    """Segment lengths, masses and centre-of-mass ratios of one leg (the known part).

    ``foot_length_m`` is the foot's effective length, from the ankle to the
    sole's contact point (Table 2 footnote).  The CoM ratios are not given by
    the paper; 0.5 (mid-segment) is the issue's convention.
    """

    thigh_length_m: float
    shank_length_m: float
    foot_length_m: float
    thigh_mass_kg: float
    shank_mass_kg: float
    foot_mass_kg: float
    thigh_com_ratio: float = 0.5
    shank_com_ratio: float = 0.5
    foot_com_ratio: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
            if f.name.endswith("_ratio"):
                if not 0.0 <= value <= 1.0:
                    raise ValueError(f"{f.name} must be within [0, 1], got {value!r}")
            elif value <= 0:
                raise ValueError(f"{f.name} must be positive, got {value!r}")

    @property
    def lengths_m(self) -> np.ndarray:
        return np.array([self.thigh_length_m, self.shank_length_m, self.foot_length_m])

    @property
    def masses_kg(self) -> np.ndarray:
        return np.array([self.thigh_mass_kg, self.shank_mass_kg, self.foot_mass_kg])

    @property
    def com_ratios(self) -> np.ndarray:
        return np.array([self.thigh_com_ratio, self.shank_com_ratio, self.foot_com_ratio])

    def levers(self) -> np.ndarray:
        """``a[i, j]``: lever of segment i's CoM on absolute angle j (m)."""
        lengths, r = self.lengths_m, self.com_ratios
        a = np.zeros((3, 3))
        for i in range(3):
            a[i, :i] = lengths[:i]
            a[i, i] = r[i] * lengths[i]
        return a

    def inertia_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """``(h, b)``: mass part of ``h_jk`` (without the J_j) and ``b_j`` of the module docstring."""
        a, m = self.levers(), self.masses_kg
        return np.einsum("i,ij,ik->jk", m, a, a), m @ a


#: Table 2: the nominal subject of the simulation check (CoM ratios: the issue's 0.5).
TABLE2_GEOMETRY = LegGeometry(0.45, 0.45, 0.15, 10.0, 4.0, 1.5)


@dataclass(frozen=True)
class LegParameters:
    """The 9 unknowns: joint stiffness (N m/rad), damping (N m s/rad), inertia about the CoM (kg m^2)."""

    K1: float
    K2: float
    K3: float
    C1: float
    C2: float
    C3: float
    J1: float
    J2: float
    J3: float

    def __post_init__(self) -> None:
        for name in PARAMETER_NAMES:
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")

    @classmethod
    def from_vector(cls, values) -> "LegParameters":
        values = [float(v) for v in values]
        if len(values) != 9:
            raise ValueError(f"need 9 parameter values ({', '.join(PARAMETER_NAMES)}), got {len(values)}")
        return cls(*values)

    def as_vector(self) -> np.ndarray:
        return np.array([getattr(self, n) for n in PARAMETER_NAMES])

    def as_dict(self) -> dict[str, float]:
        return {n: float(getattr(self, n)) for n in PARAMETER_NAMES}

    @property
    def stiffness(self) -> np.ndarray:
        return np.array([self.K1, self.K2, self.K3])

    @property
    def damping(self) -> np.ndarray:
        return np.array([self.C1, self.C2, self.C3])

    @property
    def inertia(self) -> np.ndarray:
        return np.array([self.J1, self.J2, self.J3])


#: Table 3: nominal parameters of the simulation check.
TABLE3_NOMINAL = LegParameters(200.0, 100.0, 25.0, 40.0, 20.0, 10.0, 0.15, 0.05, 0.005)
#: Table 3: the paper's identified values (for comparison only).
TABLE3_IDENTIFIED = LegParameters(206.0, 102.5, 25.8, 39.2, 21.0, 9.2, 0.159, 0.048, 0.0047)

#: Table 4: the three subjects' segment data (CoM ratios not given: 0.5).
TABLE4_SUBJECTS = {
    1: LegGeometry(0.454, 0.451, 0.141, 8.31, 3.53, 1.32),
    2: LegGeometry(0.447, 0.441, 0.1351, 10.10, 4.25, 1.21),
    3: LegGeometry(0.444, 0.443, 0.131, 12.61, 4.41, 1.38),
}

#: Table 8: geometric (SolidWorks) estimates of (J1, J2, J3) in kg m^2 per subject.
TABLE8_GEOMETRIC_INERTIA = {
    1: (0.156, 0.065, 0.0079),
    2: (0.194, 0.0766, 0.00585),
    3: (0.2321, 0.0816, 0.0085),
}


def geometric_inertia_estimate(geometry: LegGeometry) -> np.ndarray:
    """(J1, J2, J3) about each CoM from Winter's radii of gyration: ``m (rho l)^2``.

    The anthropometric stand-in for the paper's SolidWorks estimates (Table 8);
    for Table 4's subjects it is within 40 % of them (the foot, whose
    "effective length" is not Winter's heel-to-toe length, differs most).

    Examples
    --------
    >>> np.round(geometric_inertia_estimate(TABLE4_SUBJECTS[1]), 4).tolist()
    [0.1787, 0.0655, 0.0059]
    """
    rho = np.array([WINTER_RADIUS_OF_GYRATION[s] for s in ("thigh", "shank", "foot")])
    return geometry.masses_kg * (rho * geometry.lengths_m) ** 2


def segment_angles(q: np.ndarray) -> np.ndarray:
    """Absolute segment angles ``phi = L q`` (works on ``(..., 3)`` arrays)."""
    return np.cumsum(q, axis=-1)


def foot_position(geometry: LegGeometry, q: np.ndarray) -> np.ndarray:
    """Eq. 4: depth ``y`` (m) of the sole's contact point below the hip.

    Examples
    --------
    >>> round(float(foot_position(TABLE2_GEOMETRY, np.radians([90.0, 0.0, -90.0]))), 12)
    0.9
    """
    return np.sin(segment_angles(np.asarray(q, dtype=float))) @ geometry.lengths_m


def foot_jacobian(geometry: LegGeometry, q: np.ndarray) -> np.ndarray:
    """``J = dy/dq`` (eq. 13's row), shape ``(..., 3)``."""
    phi = segment_angles(np.asarray(q, dtype=float))
    return (geometry.lengths_m * np.cos(phi)) @ _L


def mass_matrix(geometry: LegGeometry, inertia: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``M(q) = L^T H(phi) L`` in the relative joint angles, shape ``(..., 3, 3)``."""
    h, _ = geometry.inertia_coefficients()
    h = h + np.diag(np.asarray(inertia, dtype=float))
    phi = segment_angles(np.asarray(q, dtype=float))
    H = h * np.cos(phi[..., :, None] - phi[..., None, :])
    return _L.T @ H @ _L


def _static_torque(geometry: LegGeometry, q: np.ndarray, force_N) -> np.ndarray:
    # L^T (g b cos(phi) - F l cos(phi)): gravity and the sole force in joint coordinates.
    _, b = geometry.inertia_coefficients()
    phi = segment_angles(q)
    force = np.asarray(force_N, dtype=float)[..., None]
    return (np.cos(phi) * (GRAVITY_M_PER_S2 * b - force * geometry.lengths_m)) @ _L


def rest_angles_for_pose(
    geometry: LegGeometry, params: LegParameters, pose_rad: np.ndarray, *, preload_N: float = 0.0
) -> np.ndarray:
    """Spring rest angles that make ``pose_rad`` the static equilibrium (muscle tone holds the pose).

    Examples
    --------
    >>> q0 = configuration_angles_rad(1)
    >>> rest = rest_angles_for_pose(TABLE2_GEOMETRY, TABLE3_NOMINAL, q0)
    >>> bool(np.allclose(static_equilibrium(TABLE2_GEOMETRY, TABLE3_NOMINAL, rest, initial=q0 + 0.1), q0))
    True
    """
    pose = np.asarray(pose_rad, dtype=float)
    return pose - _static_torque(geometry, pose, preload_N) / params.stiffness


def static_equilibrium(
    geometry: LegGeometry,
    params: LegParameters,
    rest_angles_rad: np.ndarray,
    *,
    force_N: float = 0.0,
    initial: np.ndarray | None = None,
    tol: float = 1e-13,
    max_iter: int = 50,
) -> np.ndarray:
    """Exact static equilibrium ``K (q - q_rest) = L^T (g b - F l) cos(phi)`` by Newton's method.

    Raises
    ------
    ValueError
        If Newton's method does not converge (no equilibrium near ``initial``).
    """
    rest = np.asarray(rest_angles_rad, dtype=float)
    q = rest.copy() if initial is None else np.asarray(initial, dtype=float).copy()
    _, b = geometry.inertia_coefficients()
    weights = GRAVITY_M_PER_S2 * b - force_N * geometry.lengths_m
    for _ in range(max_iter):
        residual = params.stiffness * (q - rest) - _static_torque(geometry, q, force_N)
        jac = np.diag(params.stiffness) + _L.T @ np.diag(weights * np.sin(segment_angles(q))) @ _L
        step = np.linalg.solve(jac, residual)
        q = q - step
        if np.max(np.abs(step)) < tol:
            return q
    raise ValueError("static equilibrium: Newton's method did not converge")


class LegDynamics:
    """Eq. 2 with its constants precomputed, for fast repeated evaluation.

    ``accelerations`` is vectorised over leading axes (time samples, or a batch
    of trajectories); the rest angles may differ per trajectory.
    """

    def __init__(self, geometry: LegGeometry, params: LegParameters, rest_angles_rad: np.ndarray):
        h, b = geometry.inertia_coefficients()
        self.geometry = geometry
        self.params = params
        h = h + np.diag(params.inertia)
        self._consts = (
            tuple(float(h[i, j]) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))),
            tuple(float(v) for v in GRAVITY_M_PER_S2 * b),
            tuple(float(v) for v in geometry.lengths_m),
        )
        self._KC = (tuple(float(v) for v in params.stiffness), tuple(float(v) for v in params.damping))
        self.rest_angles_rad = rest_angles_rad

    def accelerations(self, q: np.ndarray, qd: np.ndarray, force_N) -> np.ndarray:
        """Joint accelerations (rad/s^2) for ``q``, ``qd`` of shape ``(..., 3)`` and the upward sole force."""
        rest = self.rest_angles_rad
        a1, a2, a3 = self._terms(
            q[..., 0], q[..., 1], q[..., 2], qd[..., 0], qd[..., 1], qd[..., 2], force_N,
            rest[..., 0], rest[..., 1], rest[..., 2], np.cos, np.sin,
        )
        return np.stack(np.broadcast_arrays(a1, a2, a3), axis=-1)

    def accelerations_scalar(self, q: tuple, qd: tuple, force_N: float) -> tuple[float, float, float]:
        """:meth:`accelerations` for one state in Python floats (the real-time simulator's path)."""
        r = self._rest_floats
        return self._terms(q[0], q[1], q[2], qd[0], qd[1], qd[2], force_N, r[0], r[1], r[2], math.cos, math.sin)

    @property
    def rest_angles_rad(self) -> np.ndarray:
        return self._rest

    @rest_angles_rad.setter
    def rest_angles_rad(self, value) -> None:
        self._rest = np.asarray(value, dtype=float)
        self._rest_floats = tuple(float(v) for v in self._rest.reshape(-1, 3)[0])

    def _terms(self, q1, q2, q3, qd1, qd2, qd3, f, rest1, rest2, rest3, cos, sin):
        # Written out element by element so that the same code serves numpy arrays
        # (whole records at once) and Python floats (one 1 ms step): numpy's
        # per-call overhead would dominate 3 x 3 algebra in the latter.
        (h11, h12, h13, h22, h23, h33), (gb1, gb2, gb3), (l1, l2, l3) = self._consts
        (K1, K2, K3), (C1, C2, C3) = self._KC
        w1 = qd1
        w2 = w1 + qd2
        w3 = w2 + qd3
        p2 = q1 + q2
        p3 = p2 + q3
        c1, c2, c3 = cos(q1), cos(p2), cos(p3)
        s1, s2, s3 = sin(q1), sin(p2), sin(p3)
        c12, c13, c23 = c1 * c2 + s1 * s2, c1 * c3 + s1 * s3, c2 * c3 + s2 * s3
        s12, s13, s23 = s1 * c2 - c1 * s2, s1 * c3 - c1 * s3, s2 * c3 - c2 * s3
        H12, H13, H23 = h12 * c12, h13 * c13, h23 * c23
        # M = L^T H L: M_ij sums H_ab over a >= i, b >= j.
        m23 = H23 + h33
        m22 = h22 + 2.0 * H23 + h33
        m13 = H13 + m23
        m12 = H12 + H13 + m22
        m11 = h11 + 2.0 * (H12 + H13) + m22
        # Generalised forces on the absolute angles: gravity, sole force, centripetal.
        v1, v2, v3 = w1 * w1, w2 * w2, w3 * w3
        g1 = c1 * (gb1 - f * l1) - (h12 * s12 * v2 + h13 * s13 * v3)
        g2 = c2 * (gb2 - f * l2) + (h12 * s12 * v1 - h23 * s23 * v3)
        g3 = c3 * (gb3 - f * l3) + (h13 * s13 * v1 + h23 * s23 * v2)
        # ... mapped to the joint angles (L^T), with the joint springs and dampers.
        r3 = g3 - C3 * qd3 - K3 * (q3 - rest3)
        r2 = g2 + g3 - C2 * qd2 - K2 * (q2 - rest2)
        r1 = g1 + g2 + g3 - C1 * qd1 - K1 * (q1 - rest1)
        # Symmetric 3 x 3 solve by the adjugate.
        a11 = m22 * h33 - m23 * m23
        a12 = m13 * m23 - m12 * h33
        a13 = m12 * m23 - m13 * m22
        a22 = m11 * h33 - m13 * m13
        a23 = m12 * m13 - m11 * m23
        a33 = m11 * m22 - m12 * m12
        inv_det = 1.0 / (m11 * a11 + m12 * a12 + m13 * a13)
        return (
            (a11 * r1 + a12 * r2 + a13 * r3) * inv_det,
            (a12 * r1 + a22 * r2 + a23 * r3) * inv_det,
            (a13 * r1 + a23 * r2 + a33 * r3) * inv_det,
        )


def accelerations(
    geometry: LegGeometry,
    params: LegParameters,
    rest_angles_rad: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    force_N,
) -> np.ndarray:
    """Joint accelerations of eq. 2, vectorised over leading axes of ``q``, ``qd`` (``(..., 3)``) and ``force_N``."""
    dyn = LegDynamics(geometry, params, rest_angles_rad)
    return dyn.accelerations(np.asarray(q, dtype=float), np.asarray(qd, dtype=float), force_N)


def state_derivative(geometry, params, rest_angles_rad, x: np.ndarray, force_N) -> np.ndarray:
    """``f(X) + g(X) u`` of eqs. 5-7 for the state ``X = (q, qd)``, shape ``(..., 6)``."""
    x = np.asarray(x, dtype=float)
    acc = accelerations(geometry, params, rest_angles_rad, x[..., :3], x[..., 3:], force_N)
    return np.concatenate([x[..., 3:], acc], axis=-1)


@dataclass(frozen=True)
class LinearLeg:
    """Continuous linear model ``xdot = A x + B dF``, ``d = C x`` about a pose (eqs. 10-13).

    ``x = (q - q0, qd)``; ``d`` is the upward foot displacement (m), ``dF`` the
    upward force deviation (N).  ``stiffness``, ``damping`` and ``mass`` are the
    second-order matrices ``M0 dqdd + C dqd + K_eff dq = -J0^T dF``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    jacobian: np.ndarray
    pose_rad: np.ndarray


def linearize(
    geometry: LegGeometry,
    params: LegParameters,
    pose_rad: np.ndarray,
    *,
    rest_angles_rad: np.ndarray | None = None,
    preload_N: float = 0.0,
) -> LinearLeg:
    """Eqs. 8-13 analytically at ``pose_rad`` with zero velocity.

    With ``rest_angles_rad=None`` the rest angles make the pose the equilibrium
    (the issue's convention).  Otherwise the pose need not be an equilibrium and
    the Jacobian includes the ``dM^-1/dq`` term acting on the residual torque
    (eq. 8 about an arbitrary X0).

    Examples
    --------
    >>> lin = linearize(TABLE2_GEOMETRY, TABLE3_NOMINAL, configuration_angles_rad(1))
    >>> bool(np.all(np.linalg.eigvals(lin.A).real < 0))
    True
    """
    q0 = np.asarray(pose_rad, dtype=float)
    h, b = geometry.inertia_coefficients()
    lengths = geometry.lengths_m
    M = mass_matrix(geometry, params.inertia, q0)
    phi = segment_angles(q0)
    weights = GRAVITY_M_PER_S2 * b - preload_N * lengths
    K_eff = np.diag(params.stiffness) + _L.T @ np.diag(weights * np.sin(phi)) @ _L
    if rest_angles_rad is not None:
        # Off-equilibrium: d(M^-1 tau)/dq = M^-1 (dtau/dq - dM/dq_m M^-1 tau).
        tau = _static_torque(geometry, q0, preload_N) - params.stiffness * (q0 - rest_angles_rad)
        acc0 = np.linalg.solve(M, tau)
        hj = h + np.diag(params.inertia)
        dM = np.empty((3, 3))
        for m in range(3):
            # dH_jk/dphi_m = -h_jk sin(phi_j - phi_k) (delta_jm - delta_km); dphi/dq_m = L[:, m].
            dphi = _L[:, m]
            dH = -hj * np.sin(phi[:, None] - phi[None, :]) * (dphi[:, None] - dphi[None, :])
            dM[:, m] = (_L.T @ dH @ _L) @ acc0
        K_eff = K_eff + dM
    J0 = foot_jacobian(geometry, q0)
    Minv = np.linalg.inv(M)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = -Minv @ K_eff
    A[3:, 3:] = -Minv @ np.diag(params.damping)
    B = np.zeros((6, 1))
    B[3:, 0] = -Minv @ J0
    C = np.zeros((1, 6))
    C[0, :3] = -J0
    return LinearLeg(A, B, C, M, np.diag(params.damping), K_eff, J0, q0)


def linearize_numerically(
    geometry, params, pose_rad, *, rest_angles_rad=None, preload_N: float = 0.0, step: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """Central finite differences of :func:`state_derivative` (the check of :func:`linearize`)."""
    q0 = np.asarray(pose_rad, dtype=float)
    rest = rest_angles_for_pose(geometry, params, q0, preload_N=preload_N) if rest_angles_rad is None else rest_angles_rad
    x0 = np.concatenate([q0, np.zeros(3)])
    A = np.empty((6, 6))
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = step
        A[:, j] = (state_derivative(geometry, params, rest, x0 + dx, preload_N) - state_derivative(geometry, params, rest, x0 - dx, preload_N)) / (2 * step)
    df = step * 1e3
    B = (state_derivative(geometry, params, rest, x0, preload_N + df) - state_derivative(geometry, params, rest, x0, preload_N - df)) / (2 * df)
    return A, B[:, None]


def equilibrium_estimate(geometry, params, pose_rad, rest_angles_rad, *, preload_N: float = 0.0) -> np.ndarray:
    """Corrected eq. 12: ``X_eq ~ X0 - A^-1 f(X0)`` (the printed ``+`` is a sign error)."""
    q0 = np.asarray(pose_rad, dtype=float)
    lin = linearize(geometry, params, q0, rest_angles_rad=rest_angles_rad, preload_N=preload_N)
    x0 = np.concatenate([q0, np.zeros(3)])
    f0 = state_derivative(geometry, params, rest_angles_rad, x0, preload_N)
    return x0 - np.linalg.solve(lin.A, f0)


def discretize_zoh(A: np.ndarray, B: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 14: ``Ad = e^{AT}``, ``Bd = (e^{AT} - I) A^-1 B``, batched over leading axes.

    Computed as the exponential of ``[[A, B], [0, 0]] T``, which equals eq. 14
    when A is invertible and needs no inverse.

    Examples
    --------
    >>> Ad, Bd = discretize_zoh(np.array([[-2.0]]), np.array([[1.0]]), 0.5)
    >>> round(float(Ad[0, 0]), 6), round(float(Bd[0, 0]), 6)
    (0.367879, 0.31606)
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = A.shape[-1], B.shape[-1]
    aug = np.zeros(A.shape[:-2] + (n + m, n + m))
    aug[..., :n, :n] = A * period_s
    aug[..., :n, n:] = B * period_s
    E = expm(aug)
    return E[..., :n, :n], E[..., :n, n:]


def foot_model_matrices(mass_kg, damping_N_s_per_m, stiffness_N_per_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 1, ``M x'' + C x' + K x = F``, as ``(A, B, C)`` with ``x`` upward (batched over leading axes)."""
    m = np.asarray(mass_kg, dtype=float)
    c = np.asarray(damping_N_s_per_m, dtype=float)
    k = np.asarray(stiffness_N_per_m, dtype=float)
    shape = np.broadcast_shapes(m.shape, c.shape, k.shape)
    A = np.zeros(shape + (2, 2))
    A[..., 0, 1] = 1.0
    A[..., 1, 0] = -k / m
    A[..., 1, 1] = -c / m
    B = np.zeros(shape + (2, 1))
    B[..., 1, 0] = 1.0 / m
    C = np.zeros(shape + (1, 2))
    C[..., 0, 0] = 1.0
    return A, B, C


def exponential_integrator_matrices(A: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, Gamma1, Gamma2)`` for a 3-vector acting on the velocity rows, batched over leading axes.

    ``Phi = e^{AT}``, ``Gamma1 = int_0^T e^{A(T-s)} E ds`` and
    ``Gamma2 = int_0^T e^{A(T-s)} E s/T ds`` with ``E = [0; I3]``: with them a
    first-order-hold input ``w(t)`` from ``w_k`` to ``w_{k+1}`` advances
    ``x_{k+1} = Phi x_k + Gamma1 w_k + Gamma2 (w_{k+1} - w_k)`` exactly.
    """
    A = np.asarray(A, dtype=float)
    aug = np.zeros(A.shape[:-2] + (12, 12))
    aug[..., :6, :6] = A * period_s
    aug[..., 3:6, 6:9] = np.eye(3) * period_s
    aug[..., 6:9, 9:12] = np.eye(3)
    E = expm(aug)
    return E[..., :6, :6], E[..., :6, 6:9], E[..., :6, 9:12]


def lti_state_filter(F: np.ndarray, w: np.ndarray, *, x0: np.ndarray | None = None) -> np.ndarray:
    """States of ``x_{k+1} = F x_k + w_k`` for ``k = 0..n-1`` (``x_0 = x0`` or 0), shape ``(n, dim)``.

    Runs in modal coordinates with one first-order ``scipy.signal.lfilter``
    per eigenvalue (compiled, so a 20 000-sample record takes about a
    millisecond); falls back to a plain loop when F is nearly defective.

    Examples
    --------
    >>> lti_state_filter(np.array([[0.5]]), np.ones((3, 1)))[:, 0].tolist()
    [0.0, 1.0, 1.5]
    """
    from scipy.signal import lfilter

    F = np.asarray(F, dtype=float)
    w = np.asarray(w, dtype=float)
    n, dim = w.shape
    start = np.zeros(dim) if x0 is None else np.asarray(x0, dtype=float)
    lam, V = np.linalg.eig(F)
    if np.linalg.cond(V) < 1e8:
        z_in = np.linalg.solve(V, w.T)  # (dim, n) complex
        z0 = np.linalg.solve(V, start.astype(complex))
        z = np.empty((dim, n), dtype=complex)
        done = np.zeros(dim, dtype=bool)
        for i in range(dim):
            if done[i]:
                continue
            # z_k = lam z_{k-1} + in_{k-1}: in delayed by one sample, through 1/(1 - lam z^-1).
            shifted = np.concatenate([[z0[i]], z_in[i, :-1]])
            zi = lfilter([1.0], [1.0, -lam[i]], shifted)
            z[i] = zi
            done[i] = True
            if abs(lam[i].imag) > 0:
                # The conjugate mode of a real system is the conjugate trajectory.
                j = np.flatnonzero(~done & np.isclose(lam, lam[i].conj(), rtol=1e-12, atol=1e-14))
                if j.size:
                    z[j[0]] = zi.conj() if np.allclose(z_in[j[0]], z_in[i].conj()) else lfilter(
                        [1.0], [1.0, -lam[j[0]]], np.concatenate([[z0[j[0]]], z_in[j[0], :-1]])
                    )
                    done[j[0]] = True
        return (V @ z).real.T
    x = np.empty((n, dim))
    x[0] = start
    for k in range(n - 1):
        x[k + 1] = F @ x[k] + w[k]
    return x


def _picard_trajectory(dyn, lin, Phi, G1, G2, Bd, force, *, preload_N=0.0, tol_rad=1e-12, max_iter=40):
    # Whole-record fixed point of the exponential trapezoid scheme
    # x_{k+1} = Phi x_k + Bd u_k + (G1 - G2) n(x_k, u_k) + G2 n(x_{k+1}, u_k):
    # the linear part exactly, the nonlinear remainder n = f - A x - B u held
    # first-order over each sample.  Each iteration is vectorised over time.
    pose = lin.pose_rad
    A_acc, B_acc = lin.A[3:, :], lin.B[3:, 0]
    u = force
    x_lin = lti_state_filter(Phi, np.outer(u, Bd))
    extra = np.zeros_like(x_lin)

    def remainder(x, uu):
        acc = dyn.accelerations(pose + x[:, :3], x[:, 3:], preload_N + uu)
        return acc - x @ A_acc.T - np.outer(uu, B_acc)

    for _ in range(max_iter):
        x = x_lin + extra
        n_start = remainder(x[:-1], u[:-1])
        n_end = remainder(x[1:], u[:-1])
        w = np.zeros_like(x)
        w[:-1] = n_start @ (G1 - G2).T + n_end @ G2.T
        new_extra = lti_state_filter(Phi, w)
        change = float(np.max(np.abs(new_extra - extra)[:, :3])) if new_extra.size else 0.0
        extra = new_extra
        if not np.isfinite(change):
            break
        if change < tol_rad:
            return x_lin, x_lin + extra
    raise ValueError("nonlinear leg: the whole-record fixed point did not converge (excitation far outside the linear range?)")


def simulate_nonlinear(
    geometry: LegGeometry,
    params: LegParameters,
    pose_rad: np.ndarray,
    force_N: np.ndarray,
    period_s: float,
    *,
    method: str = "picard",
    substeps: int = 1,
    preload_N: float = 0.0,
    return_linear: bool = False,
):
    """Displacement (upward, m) of the nonlinear leg driven by a sampled force held over each period (ZOH).

    Started at rest at the pose's equilibrium.  ``d[k]`` is the displacement
    at ``t = k T``, before ``force_N[k]`` acts.  ``force_N`` may be ``(n,)`` or
    ``(batch, n)`` (then ``pose_rad`` is ``(3,)`` or ``(batch, 3)``).

    ``method="picard"`` (default): the exponential trapezoid scheme (linear part
    exact, nonlinear remainder first-order held over each sample) solved as a
    fixed point over the whole record, each iteration vectorised over time;
    fast, so it is what the identification uses to fit the nonlinear model.
    ``return_linear=True`` (this method only) also returns the linear (ZOH,
    eq. 14) model's displacement for the same force: ``(d_nonlinear, d_linear)``.

    Raises
    ------
    ValueError
        For an unknown method, ``return_linear`` with another method, or when
        the whole-record fixed point does not converge (an excitation far
        outside the linear range).

    ``method="etd2"``: the exponential time-differencing RK2 scheme
    of Cox and Matthews, time-stepping the full nonlinear eq. 2 written as
    ``xdot = A x + B u + n(x, u)``; the stiff linear part (a pole near
    -750 rad/s at Table 3's parameters) is integrated exactly, the small
    remainder ``n`` to second order.  ``method="rk4"``: classical RK4 with
    ``substeps`` steps per sample (the independent check of the former).
    """
    if return_linear and method != "picard":
        raise ValueError("return_linear needs method='picard'")
    force = np.atleast_2d(np.asarray(force_N, dtype=float))
    batch = force.shape[0]
    poses = np.array(np.broadcast_to(np.asarray(pose_rad, dtype=float), (batch, 3)))
    rest = np.stack([rest_angles_for_pose(geometry, params, p, preload_N=preload_N) for p in poses])
    dyn = LegDynamics(geometry, params, rest)
    y0 = foot_position(geometry, poses)
    out = np.empty_like(force)
    if method == "rk4" and batch == 1:
        # One trajectory: Python floats (numpy's per-call overhead would dominate).
        one = LegDynamics(geometry, params, rest[0])
        h = period_s / substeps
        x = [float(v) for v in poses[0]] + [0.0, 0.0, 0.0]

        def f1(s, u):
            a = one.accelerations_scalar(s[:3], s[3:], u)
            return [s[3], s[4], s[5], a[0], a[1], a[2]]

        qs = np.empty((force.shape[1], 3))
        for k in range(force.shape[1]):
            qs[k] = x[:3]
            u = preload_N + float(force[0, k])
            for _ in range(substeps):
                k1 = f1(x, u)
                k2 = f1([a + 0.5 * h * b for a, b in zip(x, k1)], u)
                k3 = f1([a + 0.5 * h * b for a, b in zip(x, k2)], u)
                k4 = f1([a + h * b for a, b in zip(x, k3)], u)
                x = [a + (h / 6.0) * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
        out[0] = -(foot_position(geometry, qs) - y0[0])
        return out.reshape(np.shape(force_N))
    if method == "rk4":
        x = np.concatenate([poses, np.zeros_like(poses)], axis=1)
        h = period_s / substeps

        def f(state, u):
            return np.concatenate([state[:, 3:], dyn.accelerations(state[:, :3], state[:, 3:], u)], axis=1)

        for k in range(force.shape[1]):
            out[:, k] = -(foot_position(geometry, x[:, :3]) - y0)
            u = preload_N + force[:, k]
            for _ in range(substeps):
                k1 = f(x, u)
                k2 = f(x + 0.5 * h * k1, u)
                k3 = f(x + 0.5 * h * k2, u)
                k4 = f(x + h * k3, u)
                x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return out.reshape(np.shape(force_N))
    if method == "picard":
        lin_out = np.empty_like(force)
        for i in range(batch):
            lin = linearize(geometry, params, poses[i], preload_N=preload_N)
            Phi, G1, G2 = exponential_integrator_matrices(lin.A, period_s)
            Bd = G1 @ lin.B[3:, 0]
            one = LegDynamics(geometry, params, rest[i])
            x_lin, x_nl = _picard_trajectory(one, lin, Phi, G1, G2, Bd, force[i] + 0.0, preload_N=preload_N)
            out[i] = -(foot_position(geometry, poses[i] + x_nl[:, :3]) - y0[i])
            lin_out[i] = x_lin @ lin.C[0]
        if return_linear:
            return out.reshape(np.shape(force_N)), lin_out.reshape(np.shape(force_N))
        return out.reshape(np.shape(force_N))
    if method != "etd2":
        raise ValueError(f"method must be 'picard', 'etd2' or 'rk4', got {method!r}")
    lins = [linearize(geometry, params, p, preload_N=preload_N) for p in poses]
    A = np.stack([lin.A for lin in lins])
    B = np.stack([lin.B[:, 0] for lin in lins])
    Phi, G1, G2 = exponential_integrator_matrices(A, period_s)
    Bd = np.einsum("nij,nj->ni", G1, B[:, 3:])  # Gamma1 E picks B's velocity rows
    A_acc = A[:, 3:, :]
    B_acc = B[:, 3:]
    PhiT, G1T, G2T = Phi.transpose(0, 2, 1), G1.transpose(0, 2, 1), G2.transpose(0, 2, 1)

    def remainder(dx, u):
        # n(x, u) = f(x, u) - A x - B u on the velocity rows (x relative to the equilibrium).
        acc = dyn.accelerations(poses + dx[:, :3], dx[:, 3:], preload_N + u)
        return acc - np.einsum("nij,nj->ni", A_acc, dx) - B_acc * u[:, None]

    dx = np.zeros((batch, 6))
    for k in range(force.shape[1]):
        out[:, k] = -(foot_position(geometry, poses + dx[:, :3]) - y0)
        u = force[:, k]
        n0 = remainder(dx, u)
        base = np.einsum("nj,nji->ni", dx, PhiT) + Bd * u[:, None]
        pred = base + np.einsum("nj,nji->ni", n0, G1T)
        n1 = remainder(pred, u)
        dx = pred + np.einsum("nj,nji->ni", n1 - n0, G2T)
    return out.reshape(np.shape(force_N))


@dataclass(frozen=True)
class FootImpedance:
    """Equivalent (m_f, c_f, k_f) at the foot: the 1-DOF model of eq. 1 seen by the actuator."""

    mass_kg: float
    damping_N_s_per_m: float
    stiffness_N_per_m: float

    def as_dict(self) -> dict[str, float]:
        return {
            "mass_kg": self.mass_kg,
            "damping_N_s_per_m": self.damping_N_s_per_m,
            "stiffness_N_per_m": self.stiffness_N_per_m,
        }


def equivalent_foot_impedance(
    geometry: LegGeometry,
    params: LegParameters,
    pose_rad: np.ndarray,
    *,
    band_hz: tuple[float, float] = (0.0, 5.0),
    n_frequencies: int = 200,
) -> FootImpedance:
    """Equivalent (m_f, c_f, k_f) at the foot: the 3-DOF driving-point impedance fitted in a band.

    The linear leg's compliance seen by the actuator is
    ``G(s) = J0 (M0 s^2 + C s + K_eff)^-1 J0^T`` (m/N).  ``k_f = 1/G(0)`` exactly
    (static stiffness); ``c_f`` and ``m_f`` are the least-squares fit of
    ``Im Z = c w`` and ``Re Z = k_f - m w^2`` to ``Z = 1/G(jw)`` over ``band_hz``
    (the band the stability analysis and a 1-DOF PEM fit see).  ``m_f`` is
    clipped at 0 (a 3-DOF leg is not a 1-DOF mass at every frequency).

    Examples
    --------
    >>> z = equivalent_foot_impedance(TABLE2_GEOMETRY, TABLE3_NOMINAL, configuration_angles_rad(1))
    >>> z.stiffness_N_per_m > 0 and z.damping_N_s_per_m > 0
    True
    """
    lin = linearize(geometry, params, pose_rad)
    J = lin.jacobian
    k_f = 1.0 / float(J @ np.linalg.solve(lin.stiffness, J))
    w = 2 * np.pi * np.linspace(max(band_hz[0], 1e-3), band_hz[1], n_frequencies)
    dyn = lin.stiffness[None] + 1j * w[:, None, None] * lin.damping[None] - (w**2)[:, None, None] * lin.mass[None]
    G = np.einsum("i,wi->w", J, np.linalg.solve(dyn, np.broadcast_to(J, (w.size, 3)).astype(complex)[..., None])[..., 0])
    Z = 1.0 / G
    c_f = float(np.sum(Z.imag * w) / np.sum(w * w))
    m_f = float(max(0.0, np.sum((k_f - Z.real) * w**2) / np.sum(w**4)))
    return FootImpedance(m_f, c_f, k_f)

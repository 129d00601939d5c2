"""Discrete closed loop of a servo-pneumatic leg actuator under admittance control.

Pure computation of the stability analysis of seed 002 (Fathi & Najafi,
Modares Mech. Eng. 15(6), 2015, eqs. 21-34): a third-order continuous plant
(actuator + leg impedance + first-order valve/chamber lag), sampled with a
zero-order hold at the PWM period, an inner discrete PD position loop and an
outer position-based admittance filter.

Signal chain (all discrete, period ``T = period_s``)::

    u_c = k x + G1(z) [x_d + G_ad(z) F - x]          (eq. 31)
    x = H1(z) u_c,   F = H2(z) u_c                    (eq. 32)

with ``G1 = B_c1 + B_c2 z^-1`` (eq. 12), ``G_ad = 1/(A_ad0 + A_ad1 z^-1 +
A_ad2 z^-2)`` (eq. 16) and ``H1, H2 = N1/D, N2/D`` from the ZOH model
(eqs. 25-30). Writing ``G1 = P/z`` and ``G_ad = z^2/Q`` gives the reduced
characteristic polynomial (digest, "Inferred (reduced form)")::

    Delta(z) = z D Q + P N1 Q - k z N1 Q - z^2 P N2

``Delta`` is affine in ``(A_ad0, A_ad1, A_ad2)``, which is what makes the
vectorised grid evaluation cheap: the four basis polynomials are built once
per rig and a whole ``(K_ad, C_ad)`` grid becomes one stacked eigenvalue call.

All polynomials are coefficient arrays, highest power first (``numpy.roots``
convention).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

import numpy as np
import scipy.linalg
from scipy.optimize import brentq

__all__ = [
    "RigParameters",
    "PlantPolynomials",
    "CharacteristicBasis",
    "StabilityBoundary",
    "continuous_state_space",
    "discretise_zoh",
    "plant_polynomials",
    "controller_coefficients",
    "admittance_coefficients",
    "characteristic_basis",
    "characteristic_polynomial",
    "closed_loop_poles",
    "spectral_radius",
    "spectral_radius_grid",
    "stability_boundaries",
    "negative_real_crossing_K_ad",
]


@dataclass(frozen=True)
class RigParameters:
    """Physical and controller parameters of the rig (SI units).

    Parameters
    ----------
    moving_mass_kg : float
        Moving mass of the actuator ``m`` (piston + rod + foot support).
    viscous_damping_N_s_per_m : float
        Viscous friction of the actuator ``c``.
    actuator_stiffness_N_per_m : float
        Pneumatic stiffness ``k`` at the operating point (eq. 7).
    tau_a_s : float
        Time constant of the valve + chamber lag ``G2 = 1/(tau_a s + 1)``
        (eq. 13).
    Kp_N_per_m : float
        Proportional gain ``K_P`` of the inner PD position loop (eq. 11).
    Kd_N_s_per_m : float
        Derivative gain ``K_D`` of the inner PD position loop (eq. 11).
    leg_mass_kg : float
        Equivalent leg mass ``m_f`` (eq. 10).
    leg_damping_N_s_per_m : float
        Equivalent leg damping ``c_f`` (eq. 10).
    leg_stiffness_N_per_m : float
        Equivalent leg stiffness ``k_f`` (eq. 10).
    period_s : float
        Sampling / PWM period ``T_PWM`` (ZOH period).
    M_ad_kg : float, optional
        Admittance inertia ``M_ad``. The paper neglects it (default 0).
    """

    moving_mass_kg: float
    viscous_damping_N_s_per_m: float
    actuator_stiffness_N_per_m: float
    tau_a_s: float
    Kp_N_per_m: float
    Kd_N_s_per_m: float
    leg_mass_kg: float
    leg_damping_N_s_per_m: float
    leg_stiffness_N_per_m: float
    period_s: float
    M_ad_kg: float = 0.0

    @classmethod
    def from_profile(
        cls,
        profile: Mapping[str, Any],
        actuator_stiffness_N_per_m: float | None = None,
        M_ad_kg: float = 0.0,
    ) -> "RigParameters":
        """Build the parameters from a rig profile (``hardware/profiles/*.json``).

        Parameters
        ----------
        profile : mapping
            Profile as returned by ``hardware.profiles.load_rig_profile``.
        actuator_stiffness_N_per_m : float, optional
            Operating-point stiffness ``k``; defaults to the profile's
            ``nominal_stiffness_N_per_m`` (the pneumatic stiffness is set by
            the chamber pressures and position, so it is not a rig constant).
        M_ad_kg : float, optional
            Admittance inertia (default 0, as in the paper's analysis).

        Returns
        -------
        RigParameters
        """
        k = profile["nominal_stiffness_N_per_m"] if actuator_stiffness_N_per_m is None else actuator_stiffness_N_per_m
        return cls(
            moving_mass_kg=float(profile["moving_mass_kg"]),
            viscous_damping_N_s_per_m=float(profile["viscous_damping_N_s_per_m"]),
            actuator_stiffness_N_per_m=float(k),
            tau_a_s=float(profile["tau_a_s"]),
            Kp_N_per_m=float(profile["Kp_N_per_m"]),
            Kd_N_s_per_m=float(profile["Kd_N_s_per_m"]),
            leg_mass_kg=float(profile["leg_mass_kg"]),
            leg_damping_N_s_per_m=float(profile["leg_damping_N_s_per_m"]),
            leg_stiffness_N_per_m=float(profile["leg_stiffness_N_per_m"]),
            period_s=float(profile["period_s"]),
            M_ad_kg=float(M_ad_kg),
        )

    def replace(self, **changes: float) -> "RigParameters":
        """Return a copy with some fields changed (``dataclasses.replace``).

        Examples
        --------
        >>> p = RigParameters(2.0, 80.0, 1e4, 0.03, 1e4, 100.0, 18.1, 211.0,
        ...                   1987.0, 0.016)
        >>> p.replace(actuator_stiffness_N_per_m=33e3).actuator_stiffness_N_per_m
        33000.0
        """
        return dataclasses.replace(self, **changes)

    @property
    def total_mass_kg(self) -> float:
        """``M = m + m_f`` (eq. 24)."""
        return self.moving_mass_kg + self.leg_mass_kg

    @property
    def total_damping_N_s_per_m(self) -> float:
        """``C = c + c_f`` (eq. 24)."""
        return self.viscous_damping_N_s_per_m + self.leg_damping_N_s_per_m

    @property
    def total_stiffness_N_per_m(self) -> float:
        """``K = k + k_f`` (eq. 24)."""
        return self.actuator_stiffness_N_per_m + self.leg_stiffness_N_per_m


class PlantPolynomials(NamedTuple):
    """Discrete plant ``H1 = N1/D`` (position) and ``H2 = N2/D`` (force).

    ``N1`` and ``N2`` have length 3 (``b2 z^2 + b1 z + b0``, eq. 30), ``D`` is
    monic with length 4.
    """

    N1: np.ndarray
    N2: np.ndarray
    D: np.ndarray


class CharacteristicBasis(NamedTuple):
    """Basis of ``Delta = A_ad0 E0 + A_ad1 E1 + A_ad2 E2 - F`` (length-7 arrays)."""

    E0: np.ndarray
    E1: np.ndarray
    E2: np.ndarray
    F: np.ndarray


class StabilityBoundary(NamedTuple):
    """One crossing of the unit circle along a ``K_ad`` sweep.

    Attributes
    ----------
    K_ad_N_per_m : float
        Admittance stiffness where the spectral radius equals 1.
    pole_kind : str
        ``"real"`` or ``"complex"``: the dominant pole at the crossing.
    becomes_stable : bool
        True if the loop is stable just above ``K_ad_N_per_m``.
    """

    K_ad_N_per_m: float
    pole_kind: str
    becomes_stable: bool


def continuous_state_space(params: RigParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous model of eqs. 25-26 with state ``[x, x_dot, x_ddot]``.

    Parameters
    ----------
    params : RigParameters
        Rig parameters.

    Returns
    -------
    A : ndarray, shape (3, 3)
    B : ndarray, shape (3, 1)
        ``[0, 0, 1/(M tau_a)]^T``. The paper prints ``[0, 0, 1]^T``; the
        factor ``1/(M tau_a)`` is needed to match eq. 23 (digest note).
    C : ndarray, shape (2, 3)
        Rows give the outputs ``x`` and ``F = -(k_f x + c_f x_dot + m_f x_ddot)``
        (eq. 21 with ``x_ef = 0``).
    """
    M = params.total_mass_kg
    Cm = params.total_damping_N_s_per_m
    K = params.total_stiffness_N_per_m
    tau = params.tau_a_s
    a1 = -K / (M * tau)
    a2 = -(K / M + Cm / (M * tau))
    a3 = -(1.0 / tau + Cm / M)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [a1, a2, a3]])
    B = np.array([[0.0], [0.0], [1.0 / (M * tau)]])
    C = np.array(
        [
            [1.0, 0.0, 0.0],
            [-params.leg_stiffness_N_per_m, -params.leg_damping_N_s_per_m, -params.leg_mass_kg],
        ]
    )
    return A, B, C


def discretise_zoh(A: np.ndarray, B: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (eq. 27).

    Uses the exponential of the augmented matrix ``[[A, B], [0, 0]]`` rather
    than ``(e^{AT} - I) A^{-1} B`` so that no inverse of ``A`` is needed.

    Parameters
    ----------
    A, B : ndarray
        Continuous state and input matrices.
    period_s : float
        Hold period ``T``.

    Returns
    -------
    Ad, Bd : ndarray
    """
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    phi = scipy.linalg.expm(aug * period_s)
    return phi[:n, :n], phi[:n, n:]


def plant_polynomials(params: RigParameters) -> PlantPolynomials:
    """Numerators and common denominator of ``H1`` and ``H2`` (eqs. 29-30).

    The numerators come from the Markov parameters ``h_j = C Ad^(j-1) Bd``:
    for a strictly proper ``N/D`` with ``D = z^3 + d2 z^2 + d1 z + d0``,
    ``b2 = h1``, ``b1 = h2 + d2 h1``, ``b0 = h3 + d2 h2 + d1 h1``. This is exact
    and avoids a generic ``ss2tf``.

    Parameters
    ----------
    params : RigParameters

    Returns
    -------
    PlantPolynomials
    """
    A, B, C = continuous_state_space(params)
    Ad, Bd = discretise_zoh(A, B, params.period_s)
    D = np.real(np.poly(Ad))  # monic, length 4
    h1 = (C @ Bd)[:, 0]
    h2 = (C @ Ad @ Bd)[:, 0]
    h3 = (C @ Ad @ Ad @ Bd)[:, 0]
    d2, d1 = D[1], D[2]
    b2 = h1
    b1 = h2 + d2 * h1
    b0 = h3 + d2 * h2 + d1 * h1
    N = np.stack([b2, b1, b0], axis=1)  # rows: output x, output F
    return PlantPolynomials(N1=N[0].copy(), N2=N[1].copy(), D=D)


def controller_coefficients(params: RigParameters) -> tuple[float, float]:
    """Discrete PD coefficients ``(B_c1, B_c2)`` of eq. 12.

    ``G1(z) = B_c1 + B_c2 z^-1`` with ``B_c1 = K_P + K_D/T`` and
    ``B_c2 = -K_D/T`` (backward difference, as the digest notes).
    """
    T = params.period_s
    return params.Kp_N_per_m + params.Kd_N_s_per_m / T, -params.Kd_N_s_per_m / T


def admittance_coefficients(
    K_ad_N_per_m: np.ndarray | float,
    C_ad_N_s_per_m: np.ndarray | float,
    M_ad_kg: float,
    period_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients ``(A_ad0, A_ad1, A_ad2)`` of eq. 16 (broadcasting).

    Parameters
    ----------
    K_ad_N_per_m, C_ad_N_s_per_m : array_like
        Admittance stiffness and damping.
    M_ad_kg : float
        Admittance inertia.
    period_s : float
        Sampling period ``T``.

    Returns
    -------
    A_ad0, A_ad1, A_ad2 : ndarray
    """
    K, C = np.broadcast_arrays(np.asarray(K_ad_N_per_m, float), np.asarray(C_ad_N_s_per_m, float))
    T = period_s
    a0 = M_ad_kg / T**2 + C / T + K
    a1 = -(2.0 * M_ad_kg / T**2 + C / T)
    a2 = np.full_like(a0, M_ad_kg / T**2)
    return a0, a1, a2


def characteristic_basis(params: RigParameters) -> CharacteristicBasis:
    """Polynomials ``E0, E1, E2, F`` with ``Delta = A0 E0 + A1 E1 + A2 E2 - F``.

    With ``R = z D + (P - k z) N1`` (degree 4) and ``Q = A0 z^2 + A1 z + A2``,
    ``Delta = R Q - z^2 P N2``, so ``E0 = z^2 R``, ``E1 = z R``, ``E2 = R`` and
    ``F = z^2 P N2``; all padded to degree 6 (length 7).

    Parameters
    ----------
    params : RigParameters

    Returns
    -------
    CharacteristicBasis
    """
    N1, N2, D = plant_polynomials(params)
    bc1, bc2 = controller_coefficients(params)
    k = params.actuator_stiffness_N_per_m
    P = np.array([bc1, bc2])
    R = np.polyadd(np.polymul([1.0, 0.0], D), np.polymul(np.polysub(P, [k, 0.0]), N1))
    R = _pad(R, 5)

    def shift(p: np.ndarray, n: int) -> np.ndarray:
        return _pad(np.concatenate([p, np.zeros(n)]), 7)

    F = _pad(np.polymul([1.0, 0.0, 0.0], np.polymul(P, N2)), 7)
    return CharacteristicBasis(E0=shift(R, 2), E1=shift(R, 1), E2=shift(R, 0), F=F)


def characteristic_polynomial(
    params: RigParameters, K_ad_N_per_m: float, C_ad_N_s_per_m: float
) -> np.ndarray:
    """Reduced characteristic polynomial ``Delta(z)`` (length 7).

    With ``M_ad = 0`` the constant term is zero (a trivial root at ``z = 0``),
    i.e. the effective order is 5, as stated in the digest.

    Examples
    --------
    >>> p = RigParameters(2.0, 80.0, 1e4, 0.03, 1e4, 100.0, 18.1, 211.0,
    ...                   1987.0, 0.016)
    >>> characteristic_polynomial(p, 1000.0, 15.0).shape
    (7,)
    """
    basis = characteristic_basis(params)
    a0, a1, a2 = admittance_coefficients(K_ad_N_per_m, C_ad_N_s_per_m, params.M_ad_kg, params.period_s)
    return float(a0) * basis.E0 + float(a1) * basis.E1 + float(a2) * basis.E2 - basis.F


def _pad(p: np.ndarray, length: int) -> np.ndarray:
    p = np.asarray(p, float)
    if p.size > length:
        # Only leading zeros may be dropped; anything else is a logic error.
        if np.any(p[: p.size - length] != 0.0):
            raise ValueError("polynomial degree too high")
        return p[p.size - length :].copy()
    return np.concatenate([np.zeros(length - p.size), p])


def _coefficient_stack(
    basis: CharacteristicBasis, a0: np.ndarray, a1: np.ndarray, a2: np.ndarray
) -> np.ndarray:
    return (
        a0[..., None] * basis.E0
        + a1[..., None] * basis.E1
        + a2[..., None] * basis.E2
        - basis.F
    )


def _stacked_roots(coeffs: np.ndarray) -> np.ndarray:
    """Roots of a stack of degree-6 polynomials via companion matrices.

    Same construction as ``numpy.roots`` (companion matrix of the monic
    polynomial, ``eigvals``), but batched. Requires a non-zero leading
    coefficient, which holds whenever ``A_ad0 != 0``.
    """
    lead = coeffs[..., :1]
    if np.any(lead == 0.0):
        raise ValueError("A_ad0 = 0: the characteristic polynomial drops degree")
    monic = coeffs[..., 1:] / lead
    n = monic.shape[-1]
    comp = np.zeros(coeffs.shape[:-1] + (n, n))
    comp[..., 0, :] = -monic
    idx = np.arange(n - 1)
    comp[..., idx + 1, idx] = 1.0
    return np.linalg.eigvals(comp)


def closed_loop_poles(params: RigParameters, K_ad_N_per_m: float, C_ad_N_s_per_m: float) -> np.ndarray:
    """Roots of ``Delta(z)`` (6 values; one is 0 when ``M_ad = 0``)."""
    basis = characteristic_basis(params)
    a0, a1, a2 = admittance_coefficients(K_ad_N_per_m, C_ad_N_s_per_m, params.M_ad_kg, params.period_s)
    return _stacked_roots(_coefficient_stack(basis, a0, a1, a2))


def spectral_radius(params: RigParameters, K_ad_N_per_m: float, C_ad_N_s_per_m: float) -> float:
    """Largest closed-loop pole magnitude at one admittance setting.

    Examples
    --------
    >>> p = RigParameters(2.0, 80.0, 1e4, 0.03, 1e4, 100.0, 18.1, 211.0,
    ...                   1987.0, 0.016)
    >>> 0.0 < spectral_radius(p, 5000.0, 15.0)
    True
    """
    return float(spectral_radius_grid(params, K_ad_N_per_m, C_ad_N_s_per_m))


def spectral_radius_grid(
    params: RigParameters,
    K_ad_N_per_m: np.ndarray | float,
    C_ad_N_s_per_m: np.ndarray | float,
    basis: CharacteristicBasis | None = None,
) -> np.ndarray:
    """Spectral radius of the closed loop on a broadcast ``(K_ad, C_ad)`` grid.

    The basis polynomials are built once; the coefficient arrays of all grid
    points are formed by broadcasting and their roots obtained from one
    batched ``numpy.linalg.eigvals`` on a stack of companion matrices.

    Parameters
    ----------
    params : RigParameters
    K_ad_N_per_m, C_ad_N_s_per_m : array_like
        Broadcastable arrays (e.g. from ``numpy.meshgrid``).
    basis : CharacteristicBasis, optional
        Precomputed ``characteristic_basis(params)``.

    Returns
    -------
    ndarray
        Spectral radius, broadcast shape of the inputs.
    """
    if basis is None:
        basis = characteristic_basis(params)
    a0, a1, a2 = admittance_coefficients(K_ad_N_per_m, C_ad_N_s_per_m, params.M_ad_kg, params.period_s)
    roots = _stacked_roots(_coefficient_stack(basis, a0, a1, a2))
    return np.max(np.abs(roots), axis=-1)


def stability_boundaries(
    params: RigParameters,
    C_ad_N_s_per_m: float,
    K_ad_min_N_per_m: float = 1.0,
    K_ad_max_N_per_m: float = 1e6,
    n_grid: int = 400,
    xtol_rel: float = 1e-10,
) -> list[StabilityBoundary]:
    """``K_ad`` values where the spectral radius crosses 1, at fixed ``C_ad``.

    Procedure of the paper's section 5 (digest 002.5): sweep ``K_ad`` on a
    log grid, then refine every sign change of ``rho - 1`` with ``brentq``
    (bisection-type, guaranteed since ``rho`` is continuous in ``K_ad``).

    Parameters
    ----------
    params : RigParameters
    C_ad_N_s_per_m : float
        Admittance damping.
    K_ad_min_N_per_m, K_ad_max_N_per_m : float
        Sweep range (log spaced; both must be > 0).
    n_grid : int
        Number of grid points. Crossing pairs closer together than one grid
        step can be missed; the default resolves about 3.5 % steps over six
        decades.
    xtol_rel : float
        Relative tolerance in ``K_ad`` for ``brentq``.

    Returns
    -------
    list of StabilityBoundary
        In increasing ``K_ad``.

    Examples
    --------
    >>> p = RigParameters(2.0, 80.0, 1e4, 0.03, 1e4, 100.0, 18.1, 211.0,
    ...                   1987.0, 0.016)
    >>> isinstance(stability_boundaries(p, 15.0), list)
    True
    """
    basis = characteristic_basis(params)
    grid = np.geomspace(K_ad_min_N_per_m, K_ad_max_N_per_m, n_grid)
    rho = spectral_radius_grid(params, grid, C_ad_N_s_per_m, basis=basis)
    excess = rho - 1.0

    def f(K: float) -> float:
        return float(spectral_radius_grid(params, K, C_ad_N_s_per_m, basis=basis)) - 1.0

    out: list[StabilityBoundary] = []
    sign = np.sign(excess)
    for i in np.nonzero(sign[:-1] * sign[1:] < 0)[0]:
        lo, hi = grid[i], grid[i + 1]
        K = brentq(f, lo, hi, xtol=xtol_rel * lo, rtol=4 * np.finfo(float).eps)
        a0, a1, a2 = admittance_coefficients(K, C_ad_N_s_per_m, params.M_ad_kg, params.period_s)
        roots = _stacked_roots(_coefficient_stack(basis, a0, a1, a2))
        dom = roots[np.argmax(np.abs(roots))]
        # A conjugate pair has a clearly non-zero imaginary part; a tiny one is
        # round-off on a real root.
        kind = "complex" if abs(dom.imag) > 1e-7 * max(abs(dom), 1.0) else "real"
        out.append(StabilityBoundary(float(K), kind, bool(excess[i] > 0)))
    return out


def negative_real_crossing_K_ad(params: RigParameters, C_ad_N_s_per_m: float) -> float:
    """``K_ad`` at which ``Delta(z)`` has a root at ``z = -1`` (closed form).

    Boundary 1 of the paper is a real pole leaving the unit circle through
    ``z = -1``. There ``Q(-1) = A_ad0 - A_ad1 + A_ad2 = K_ad + 2 C_ad/T +
    4 M_ad/T^2`` and ``Delta(-1) = R(-1) Q(-1) - F(-1)``, so the crossing is at
    ``K_ad = F(-1)/R(-1) - 2 C_ad/T - 4 M_ad/T^2``: boundary 1 is a straight
    line of slope ``-2/T`` in the ``(C_ad, K_ad)`` plane. Whether this root is
    the dominant one must be checked separately (``spectral_radius``).

    Parameters
    ----------
    params : RigParameters
    C_ad_N_s_per_m : float

    Returns
    -------
    float
        ``K_ad`` [N/m] (may be negative: then no crossing at positive ``K_ad``).
    """
    basis = characteristic_basis(params)
    r_m1 = float(np.polyval(basis.E2, -1.0))  # E2 = R
    f_m1 = float(np.polyval(basis.F, -1.0))
    T = params.period_s
    return f_m1 / r_m1 - 2.0 * C_ad_N_s_per_m / T - 4.0 * params.M_ad_kg / T**2

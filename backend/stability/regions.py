"""Stability regions of the seed-002 admittance loop: maps, boundary curves, robust sets.

Everything here is pure, vectorised computation on top of
:mod:`backend.stability.admittance_loop` (the reduced characteristic
polynomial ``Delta(z)`` of eqs. 21-34).

Speed
-----
A batched eigenvalue call costs about 7 us per 6 x 6 companion matrix on the
console's hardware, i.e. 0.3 s for a 200 x 200 map. The map here never forms
an eigenproblem: it bisects the spectral radius with the **Schur-Cohn test**
(a polynomial has all roots in ``|z| < r`` iff every reflection coefficient of
the Schur recursion of ``p(r z)`` has modulus < 1). Each test is ~50 array
operations over the whole grid, and the bisection starts from a bracket that
is guaranteed to hold the spectral radius (Fujiwara's bound and its converse),
so the cost is fixed by the requested relative tolerance.

Whether a point is stable (with a margin) is one Schur-Cohn test, exact up to
round-off; boundaries are found by bisecting that test between grid
neighbours, so they are as exact as the root-based procedure of
:func:`backend.stability.admittance_loop.stability_boundaries`.

Robust region
-------------
The loop is analysed at one actuator stiffness ``k`` and one leg impedance,
but during a session the piston moves along its planned stroke (``k`` changes
with position by eq. 7) and the leg impedance is only known to within its
identification error. :func:`robust_parameter_sets` lists the parameter sets a
gain must be stable for:

* ``k`` from eq. 7 at the pressure level of the profile's nominal stiffness
  (the simulator's convention: chamber-2 pressure fixed so that ``k(0)`` is
  the nominal stiffness with ``F_p = 0``; the piston sits at its stiffness
  equilibrium), sampled over the planned ``x`` range, always including the
  smallest and the largest value (``k(x)`` is convex, so those are the
  minimum inside the range and the larger end);
* the leg's ``(m_f, c_f, k_f)`` at the 8 corners of the +-2 standard-error box
  (clipped at 0) and at its centre.

Corners are enough because both boundaries are monotone in each leg
parameter (Table 2: boundary 1 rises with ``m_f`` and is flat in ``c_f``,
``k_f``; boundary 2 falls with ``m_f`` and rises with ``c_f`` and ``k_f``),
so the stable ``K_ad`` interval of every interior point contains the
intersection of the corner intervals; likewise both boundaries rise with
``k``, so its extremes bound the stroke. ``tests/stability/test_regions.py``
checks this against a dense sample of the box.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from backend.stability.admittance_loop import (
    CharacteristicBasis,
    RigParameters,
    StabilityBoundary,
    _stacked_roots,
    admittance_coefficients,
    characteristic_basis,
)
from hardware.plants.pneumatic_cylinder import (
    TABLE1_GEOMETRY,
    CylinderGeometry,
    chamber_pressures_for,
    stiffness_from_pressures,
)
from hardware.profiles import load_rig_profile

__all__ = [
    "OVERRIDE_FIELDS",
    "TABLE2_EXPECTED",
    "LegImpedance",
    "validate_rig_parameters",
    "rig_parameters",
    "short_parameters",
    "pressure_level_Pa",
    "stroke_stiffness_N_per_m",
    "stiffness_samples_N_per_m",
    "leg_box_points",
    "robust_parameter_sets",
    "characteristic_coefficients",
    "schur_stable",
    "stable_mask",
    "spectral_radius_map",
    "boundary_curves",
    "robust_stable_mask",
    "robust_poles",
    "sensitivity_table",
]

#: Short parameter names (CLI ``--set NAME=VALUE``, API ``overrides``) -> RigParameters fields.
OVERRIDE_FIELDS: dict[str, str] = {
    "m": "moving_mass_kg",
    "c": "viscous_damping_N_s_per_m",
    "k": "actuator_stiffness_N_per_m",
    "tau": "tau_a_s",
    "Kp": "Kp_N_per_m",
    "Kd": "Kd_N_s_per_m",
    "mf": "leg_mass_kg",
    "cf": "leg_damping_N_s_per_m",
    "kf": "leg_stiffness_N_per_m",
    "T": "period_s",
    "Mad": "M_ad_kg",
}

# Fields that must be > 0 (a time constant, a period, the actuator mass);
# all others must be >= 0.
_STRICTLY_POSITIVE = ("moving_mass_kg", "tau_a_s", "period_s")

#: Table 2 of seed 002: effect of *increasing* each parameter on boundary 1,
#: boundary 2 and the stable range (short names).
TABLE2_EXPECTED: dict[str, tuple[str, str, str]] = {
    "k": ("up", "up", "enlarges"),
    "c": ("down", "up", "enlarges"),
    "m": ("down", "down", "shrinks"),
    "kf": ("none", "small", "unchanged"),
    "cf": ("none", "up", "enlarges"),
    "mf": ("up", "down", "shrinks"),
    "Kp": ("up", "down", "shrinks"),
    "Kd": ("up", "up", "shifts up"),
}

# "~no effect" / "very small" in Table 2: |elasticity| below this (the same
# threshold as the calibration script's check).
_NEGLIGIBLE_ELASTICITY = 0.05


@dataclass(frozen=True)
class LegImpedance:
    """Leg impedance ``H(s) = m_f s^2 + c_f s + k_f`` (eq. 10), or its standard errors.

    Parameters
    ----------
    mass_kg : float
        ``m_f``.
    damping_N_s_per_m : float
        ``c_f``.
    stiffness_N_per_m : float
        ``k_f``.
    """

    mass_kg: float
    damping_N_s_per_m: float
    stiffness_N_per_m: float

    def __post_init__(self) -> None:
        for name in ("mass_kg", "damping_N_s_per_m", "stiffness_N_per_m"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"leg {name} must be a finite number >= 0, got {value!r}")

    @classmethod
    def coerce(cls, value: "LegImpedance | Mapping[str, float] | None") -> "LegImpedance | None":
        """Accept a ``LegImpedance``, a mapping or ``None``.

        Mapping keys may be this class's field names, the profile's
        (``leg_mass_kg``, ``leg_damping_N_s_per_m``, ``leg_stiffness_N_per_m``)
        or the short names ``mf``, ``cf``, ``kf``.
        """
        if value is None or isinstance(value, LegImpedance):
            return value
        aliases = {
            "mass_kg": ("mass_kg", "leg_mass_kg", "mf"),
            "damping_N_s_per_m": ("damping_N_s_per_m", "leg_damping_N_s_per_m", "cf"),
            "stiffness_N_per_m": ("stiffness_N_per_m", "leg_stiffness_N_per_m", "kf"),
        }
        out = {}
        for field, keys in aliases.items():
            found = [value[k] for k in keys if k in value]
            if len(found) != 1:
                raise ValueError(f"leg impedance needs exactly one of {', '.join(keys)}")
            out[field] = float(found[0])
        return cls(**out)

    @classmethod
    def of(cls, params: RigParameters) -> "LegImpedance":
        """The leg impedance inside a :class:`RigParameters`."""
        return cls(params.leg_mass_kg, params.leg_damping_N_s_per_m, params.leg_stiffness_N_per_m)


def validate_rig_parameters(params: RigParameters) -> RigParameters:
    """Raise ``ValueError`` (naming the parameter) unless ``params`` is physical.

    Every value must be finite; ``m``, ``tau_a`` and ``T`` must be > 0 and all
    others >= 0.

    Returns
    -------
    RigParameters
        ``params`` itself, for chaining.
    """
    short = {v: k for k, v in OVERRIDE_FIELDS.items()}
    for field in OVERRIDE_FIELDS.values():
        value = getattr(params, field)
        label = f"{short[field]} ({field})"
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{label} must be a finite number, got {value!r}")
        if field in _STRICTLY_POSITIVE and value <= 0:
            raise ValueError(f"{label} must be > 0, got {value!r}")
        if value < 0:
            raise ValueError(f"{label} must be >= 0, got {value!r}")
    return params


def pressure_level_Pa(nominal_stiffness_N_per_m: float, geometry: CylinderGeometry = TABLE1_GEOMETRY) -> tuple[float, float]:
    """Chamber pressures of the rig's pressure level (the simulator's convention).

    ``P2`` is fixed so that, with ``F_p = 0`` at mid-stroke, the stiffness of
    eq. 7 equals the nominal stiffness; ``P1`` balances it (eq. 4). The valve
    driver keeps these pressures at the stiffness equilibrium wherever it is.

    Returns
    -------
    P1_Pa, P2_Pa : float
        Absolute pressures.
    """
    return chamber_pressures_for(nominal_stiffness_N_per_m, 0.0, geometry)


def stroke_stiffness_N_per_m(
    nominal_stiffness_N_per_m: float,
    x_m: float | np.ndarray,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> np.ndarray:
    """Actuator stiffness (eq. 7) at position ``x`` for the nominal pressure level.

    Examples
    --------
    >>> round(float(stroke_stiffness_N_per_m(10e3, 0.0)))
    10000
    >>> bool(stroke_stiffness_N_per_m(10e3, 0.1) > 10e3)
    True
    """
    p1, p2 = pressure_level_Pa(nominal_stiffness_N_per_m, geometry)
    return stiffness_from_pressures(p1, p2, x_m, geometry)


def stiffness_samples_N_per_m(
    nominal_stiffness_N_per_m: float,
    stroke_range_m: tuple[float, float] | None,
    n: int = 5,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> np.ndarray:
    """Stiffness values the piston meets over ``stroke_range_m`` (sorted, unique).

    ``k(x)`` is convex (a sum of ``a/(b + c x)`` terms), so its range over an
    interval is ``[k(x*), max(k(lo), k(hi))]`` with ``x*`` the minimiser
    clipped to the interval; those two values are always included, with
    ``n - 2`` geometrically spaced values between them.

    Parameters
    ----------
    nominal_stiffness_N_per_m : float
        ``k(0)`` of the pressure level.
    stroke_range_m : (float, float) or None
        Planned piston range; ``None`` means mid-stroke only.
    n : int
        Number of samples (>= 2) when the range is not a point.
    geometry : CylinderGeometry, optional

    Returns
    -------
    ndarray
    """
    if stroke_range_m is None:
        return np.array([float(nominal_stiffness_N_per_m)])
    lo, hi = sorted(float(v) for v in stroke_range_m)
    half = geometry.stroke_m / 2.0
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < -half or hi > half:
        raise ValueError(f"stroke range must lie within [-{half}, {half}] m, got {stroke_range_m!r}")
    xs = np.linspace(lo, hi, 401)
    ks = stroke_stiffness_N_per_m(nominal_stiffness_N_per_m, xs, geometry)
    k_min, k_max = float(ks.min()), float(ks.max())
    if k_max - k_min <= 1e-9 * k_max:
        return np.array([k_min])
    inner = np.geomspace(k_min, k_max, max(n, 2))
    return np.unique(np.concatenate([[k_min, k_max], inner]))


def leg_box_points(leg: LegImpedance, leg_std: LegImpedance | None, n_sigma: float = 2.0) -> list[LegImpedance]:
    """Centre and the 8 corners of the ``+-n_sigma`` box around the leg values (clipped at 0).

    Returns
    -------
    list of LegImpedance
        Centre first; duplicates (zero standard errors) removed.
    """
    if leg_std is None:
        return [leg]
    axes = []
    for name in ("mass_kg", "damping_N_s_per_m", "stiffness_N_per_m"):
        v, s = getattr(leg, name), getattr(leg_std, name)
        axes.append(sorted({max(0.0, v - n_sigma * s), v + n_sigma * s}))
    out = [leg]
    for m, c, k in itertools.product(*axes):
        point = LegImpedance(m, c, k)
        if point not in out:
            out.append(point)
    return out


def rig_parameters(
    profile: Mapping[str, Any] | str,
    overrides: Mapping[str, float] | None = None,
    *,
    x_m: float = 0.0,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> RigParameters:
    """Parameters of a profile with short-name overrides applied, validated.

    Unless ``k`` is overridden, the actuator stiffness is eq. 7 at position
    ``x_m`` for the profile's pressure level (``k(0)`` = nominal stiffness).

    Parameters
    ----------
    profile : mapping or str
        A rig profile or its name (``"seed-002"``).
    overrides : mapping, optional
        ``{short name: value}``, names from :data:`OVERRIDE_FIELDS`.
    x_m : float, optional
        Piston position for the stiffness [m].
    geometry : CylinderGeometry, optional

    Returns
    -------
    RigParameters

    Raises
    ------
    ValueError
        Unknown names, non-finite or non-physical values.

    Examples
    --------
    >>> rig_parameters("seed-002", {"k": 33e3}).actuator_stiffness_N_per_m
    33000.0
    """
    if isinstance(profile, str):
        profile = load_rig_profile(profile)
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(OVERRIDE_FIELDS))
    if unknown:
        raise ValueError(f"unknown parameter(s) {', '.join(unknown)}; known: {' '.join(OVERRIDE_FIELDS)}")
    k = None
    if "k" not in overrides:
        k = float(stroke_stiffness_N_per_m(float(profile["nominal_stiffness_N_per_m"]), x_m, geometry))
    params = RigParameters.from_profile(profile, actuator_stiffness_N_per_m=k)
    for name, value in overrides.items():
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number, got {value!r}") from None
        params = params.replace(**{OVERRIDE_FIELDS[name]: value})
    return validate_rig_parameters(params)


def short_parameters(params: RigParameters) -> dict[str, float]:
    """``{short name: value}`` of every parameter (the CLI's ``params`` block)."""
    return {name: float(getattr(params, field)) for name, field in OVERRIDE_FIELDS.items()}


def robust_parameter_sets(
    params: RigParameters,
    *,
    leg: LegImpedance | Mapping[str, float] | None = None,
    leg_std: LegImpedance | Mapping[str, float] | None = None,
    stroke_range_m: tuple[float, float] | None = None,
    stiffness_fixed: bool = False,
    n_stiffness: int = 5,
    geometry: CylinderGeometry = TABLE1_GEOMETRY,
) -> list[RigParameters]:
    """Every parameter set a gain must be stable for (see the module notes).

    Parameters
    ----------
    params : RigParameters
        Rig at its nominal operating point; its ``actuator_stiffness_N_per_m``
        is taken as ``k(0)`` of the pressure level.
    leg : LegImpedance or mapping, optional
        Patient's identified leg impedance (default: the one in ``params``).
    leg_std : LegImpedance or mapping, optional
        Standard errors of ``leg``; ``None`` means exactly known.
    stroke_range_m : (float, float), optional
        Planned piston range; ``None`` means mid-stroke only.
    stiffness_fixed : bool, optional
        Use ``params``' stiffness as is (it was given explicitly, not from
        pressures), ignoring the stroke range.
    n_stiffness : int, optional
        Stiffness samples over the stroke.
    geometry : CylinderGeometry, optional

    Returns
    -------
    list of RigParameters
        The nominal leg at each stiffness comes first.
    """
    validate_rig_parameters(params)
    leg = LegImpedance.coerce(leg) or LegImpedance.of(params)
    leg_std = LegImpedance.coerce(leg_std)
    k0 = params.actuator_stiffness_N_per_m
    ks = np.array([k0]) if stiffness_fixed else stiffness_samples_N_per_m(k0, stroke_range_m, n_stiffness, geometry)
    out = []
    for point in leg_box_points(leg, leg_std):
        for k in ks:
            out.append(
                params.replace(
                    actuator_stiffness_N_per_m=float(k),
                    leg_mass_kg=point.mass_kg,
                    leg_damping_N_s_per_m=point.damping_N_s_per_m,
                    leg_stiffness_N_per_m=point.stiffness_N_per_m,
                )
            )
    return out


# --- vectorised polynomial machinery ----------------------------------------------


@functools.lru_cache(maxsize=2048)
def _cached_basis(params: RigParameters) -> CharacteristicBasis:
    # The basis (a matrix exponential and a few polynomial products, ~1-3 ms)
    # depends only on the frozen parameters; a UI dragging a gain point asks
    # for the same robust sets again and again.
    basis = characteristic_basis(params)
    for array in basis:
        array.setflags(write=False)
    return basis


def characteristic_coefficients(
    params: RigParameters,
    K_ad_N_per_m: np.ndarray | float,
    C_ad_N_s_per_m: np.ndarray | float,
    basis: CharacteristicBasis | None = None,
) -> tuple[np.ndarray, tuple[int, ...]]:
    """Coefficients of ``Delta(z)`` for a broadcast grid, coefficient axis first.

    With ``M_ad = 0`` the constant coefficient is identically zero (a root at
    ``z = 0`` that never matters) and is dropped, leaving the quintic.

    Returns
    -------
    coeffs : ndarray, shape (n + 1, N)
        Highest power first, one column per grid point.
    shape : tuple
        Broadcast shape of the grid.
    """
    if basis is None:
        basis = _cached_basis(params)
    a0, a1, a2 = admittance_coefficients(K_ad_N_per_m, C_ad_N_s_per_m, params.M_ad_kg, params.period_s)
    shape = a0.shape
    a0, a1, a2 = (v.reshape(1, -1) for v in (a0, a1, a2))
    coeffs = a0 * basis.E0[:, None] + a1 * basis.E1[:, None] + a2 * basis.E2[:, None] - basis.F[:, None]
    if params.M_ad_kg == 0.0:
        coeffs = coeffs[:-1]
    if np.any(coeffs[0] == 0.0) or not np.all(np.isfinite(coeffs)):
        raise ValueError("A_ad0 = K_ad + C_ad/T + M_ad/T^2 must be non-zero and the gains finite")
    return coeffs, shape


# Columns per block: big enough that numpy's per-call overhead is small, small
# enough that the work arrays stay in cache (measured best at 8k-16k).
_BLOCK = 16384
# Grid points per coefficient chunk: bounds the memory of a 10^6-point map to a few MB.
_CHUNK = 4 * _BLOCK


def _schur_in_place(b: np.ndarray, ok: np.ndarray, kappa: np.ndarray, t1: np.ndarray, t2: np.ndarray, tmp: np.ndarray) -> None:
    """Schur-Cohn recursion on the columns of ``b`` (destroyed); ``ok &=`` the verdicts."""
    n = b.shape[0] - 1
    for d in range(n, 0, -1):
        np.divide(b[d], b[0], out=kappa)
        np.abs(kappa, out=t1)
        np.less(t1, 1.0, out=t2)
        ok &= t2
        if d > 1:  # the last reduction is never used
            np.multiply(kappa, b[d:0:-1], out=tmp[:d])
            np.subtract(b[:d], tmp[:d], out=b[:d])


def schur_stable(coeffs: np.ndarray, radius: float | np.ndarray = 1.0) -> np.ndarray:
    """True where all roots of each polynomial lie strictly inside ``|z| < radius``.

    Schur-Cohn recursion: with reflection coefficient ``kappa = a_d / a_0``,
    ``p`` is stable iff ``|kappa| < 1`` and ``(p - kappa p*) / z`` (degree
    ``d - 1``) is stable, where ``p*`` is ``p`` with its coefficients reversed.
    A root on the circle (or a NaN) counts as not inside.

    Parameters
    ----------
    coeffs : ndarray, shape (n + 1, N)
        Real coefficients, highest power first, leading ones non-zero.
    radius : float or ndarray, shape (N,)
        Test radius ``r``: the recursion runs on ``p(r z) / r^n``.

    Returns
    -------
    ndarray of bool, shape (N,)

    Examples
    --------
    >>> c = np.array([[1.0, 1.0], [-0.5, -1.5], [0.0, 0.5]])  # z^2 - 0.5 z ; (z - 1)(z - 0.5)
    >>> schur_stable(c).tolist()
    [True, False]
    >>> schur_stable(c, 1.5).tolist()
    [True, True]
    """
    coeffs = np.asarray(coeffs, dtype=float)
    nn, N = coeffs.shape
    r = np.broadcast_to(np.asarray(radius, float), (N,))
    out = np.ones(N, bool)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for s in range(0, N, _BLOCK):
            e = min(N, s + _BLOCK)
            b = coeffs[:, s:e].copy()
            inv = 1.0 / r[s:e]
            power = inv.copy()
            # p(r z) / r^n: coefficient i (of z^(n - i)) is scaled by r^-i.
            for i in range(1, nn):
                b[i] *= power
                power *= inv
            m = e - s
            _schur_in_place(b, out[s:e], np.empty(m), np.empty(m), np.empty(m, bool), np.empty((nn - 1, m)))
    return out


def _bisect_block(scaled: np.ndarray, lo: float, hi: float, iterations: int) -> np.ndarray:
    """Geometric bisection of the spectral radius of each column in ``[lo, hi]``.

    All columns share the bracket ratio, so the midpoint and its inverse are
    updated by multiplication with a common factor: no division and no
    per-column bracket arrays.
    """
    nn, m = scaled.shape
    b = np.empty_like(scaled)
    kappa, t1, power = np.empty(m), np.empty(m), np.empty(m)
    ok, t2 = np.empty(m, bool), np.empty(m, bool)
    tmp = np.empty((nn - 1, m))
    mid = np.full(m, math.sqrt(lo * hi))
    inv = 1.0 / mid
    ratio = hi / lo
    for _ in range(iterations):
        b[0] = scaled[0]
        np.copyto(power, inv)
        for i in range(1, nn):
            np.multiply(scaled[i], power, out=b[i])
            power *= inv
        ok.fill(True)
        _schur_in_place(b, ok, kappa, t1, t2, tmp)
        # All roots inside mid: the radius is in the lower half of the bracket.
        f = ratio**0.25
        step = np.where(ok, 1.0 / f, f)
        mid *= step
        inv /= step
        ratio = math.sqrt(ratio)
    return mid


def _spectral_radius_of(coeffs: np.ndarray, rtol: float) -> np.ndarray:
    """Spectral radius of each column's polynomial by Schur-Cohn bisection."""
    n = coeffs.shape[0] - 1
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        monic = coeffs[1:] / coeffs[0]
        # M = max_i |a_i|^(1/i) brackets the spectral radius: |a_i| <= C(n, i) rho^i
        # gives rho >= M / n, and Fujiwara's bound gives rho <= 2 M.
        scale = (np.abs(monic) ** (1.0 / np.arange(1, n + 1))[:, None]).max(axis=0)
    zero = scale == 0.0  # z^n: every root at 0
    scale = np.where(zero, 1.0, scale)
    # Polynomial of z / M: the root moduli divided by M lie in [1/n, 2].
    scaled = np.empty_like(coeffs)
    scaled[0] = 1.0
    power = np.ones_like(scale)
    for i in range(1, n + 1):
        power = power / scale
        scaled[i] = monic[i - 1] * power
    lo, hi = (1.0 - 1e-9) / n, 2.0 * (1.0 + 1e-9)
    # The bracket's log-width halves each step; stop when it is below rtol.
    iterations = max(1, math.ceil(math.log2(math.log(hi / lo) / rtol)))
    out = np.empty(scale.shape)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for s in range(0, scale.size, _BLOCK):
            e = min(scale.size, s + _BLOCK)
            out[s:e] = _bisect_block(scaled[:, s:e], lo, hi, iterations)
    return np.where(zero, 0.0, scale * out)


def spectral_radius_map(
    params: RigParameters,
    K_ad_N_per_m: np.ndarray | float,
    C_ad_N_s_per_m: np.ndarray | float,
    *,
    rtol: float = 1e-5,
    basis: CharacteristicBasis | None = None,
) -> np.ndarray:
    """Spectral radius of the closed loop on a broadcast ``(K_ad, C_ad)`` grid, fast.

    Same quantity as
    :func:`backend.stability.admittance_loop.spectral_radius_grid` (largest
    root modulus of ``Delta(z)``) without eigenvalues: bisection of the
    Schur-Cohn test (module notes). About ``log2(log(2 n) / rtol)`` tests.

    Parameters
    ----------
    params : RigParameters
    K_ad_N_per_m, C_ad_N_s_per_m : array_like
        Broadcastable grids.
    rtol : float, optional
        Relative accuracy of the returned radius (default 1e-5, plenty for
        a heat map or a margin display; stability verdicts do not depend on it, see
        :func:`stable_mask`).
    basis : CharacteristicBasis, optional
        Precomputed ``characteristic_basis(params)``.

    Returns
    -------
    ndarray
        Broadcast shape of the inputs.
    """
    if not (0 < rtol < 1):
        raise ValueError("rtol must be in (0, 1)")
    return _chunked(params, K_ad_N_per_m, C_ad_N_s_per_m, basis, lambda coeffs: _spectral_radius_of(coeffs, rtol), float)


def _chunked(params, K_ad_N_per_m, C_ad_N_s_per_m, basis, fn, dtype) -> np.ndarray:
    """Apply ``fn(coeffs) -> (N,)`` chunk by chunk: memory stays bounded for large grids."""
    K, C = np.broadcast_arrays(np.asarray(K_ad_N_per_m, float), np.asarray(C_ad_N_s_per_m, float))
    k, c = K.ravel(), C.ravel()
    basis = basis if basis is not None else _cached_basis(params)
    out = np.empty(k.size, dtype)
    for s in range(0, k.size, _CHUNK):
        coeffs, _ = characteristic_coefficients(params, k[s : s + _CHUNK], c[s : s + _CHUNK], basis)
        out[s : s + _CHUNK] = fn(coeffs)
    return out.reshape(K.shape)


def stable_mask(
    params: RigParameters,
    K_ad_N_per_m: np.ndarray | float,
    C_ad_N_s_per_m: np.ndarray | float,
    *,
    max_spectral_radius: float = 1.0,
    basis: CharacteristicBasis | None = None,
) -> np.ndarray:
    """True where the spectral radius is below ``max_spectral_radius`` (one Schur-Cohn test)."""
    return _chunked(params, K_ad_N_per_m, C_ad_N_s_per_m, basis, lambda co: schur_stable(co, max_spectral_radius), bool)


def robust_stable_mask(
    parameter_sets: Sequence[RigParameters],
    K_ad_N_per_m: np.ndarray | float,
    C_ad_N_s_per_m: np.ndarray | float,
    *,
    max_spectral_radius: float = 1.0,
) -> np.ndarray:
    """True where the loop is stable with the margin for **every** parameter set.

    Each set after the first is only tested where all earlier ones passed, so
    the cost falls with the size of the robust region.
    """
    if not parameter_sets:
        raise ValueError("no parameter sets")
    K, C = np.broadcast_arrays(np.asarray(K_ad_N_per_m, float), np.asarray(C_ad_N_s_per_m, float))
    k_flat, c_flat = K.ravel(), C.ravel()
    alive = np.arange(k_flat.size)
    for p in parameter_sets:
        if alive.size == 0:
            break
        alive = alive[stable_mask(p, k_flat[alive], c_flat[alive], max_spectral_radius=max_spectral_radius)]
    mask = np.zeros(k_flat.size, bool)
    mask[alive] = True
    return mask.reshape(K.shape)


def robust_poles(
    parameter_sets: Sequence[RigParameters], K_ad_N_per_m: float, C_ad_N_s_per_m: float
) -> np.ndarray:
    """Closed-loop poles (roots of ``Delta``) of each set at one gain, shape (n_sets, n).

    Uses eigenvalues of the companion matrices (exact to round-off): this is
    the reference for a single gain check. All sets must share ``M_ad``.
    """
    coeffs = [characteristic_coefficients(p, K_ad_N_per_m, C_ad_N_s_per_m)[0][:, 0] for p in parameter_sets]
    if len({c.size for c in coeffs}) != 1:
        raise ValueError("parameter sets must share M_ad")
    return _stacked_roots(np.stack(coeffs))


# --- boundaries ----------------------------------------------------------------------


def boundary_curves(
    params: RigParameters,
    C_ad_N_s_per_m: Iterable[float] | float,
    *,
    K_ad_min_N_per_m: float = 1.0,
    K_ad_max_N_per_m: float = 1e6,
    n_grid: int = 400,
    rtol: float = 1e-10,
    max_spectral_radius: float = 1.0,
) -> list[list[StabilityBoundary]]:
    """Stability boundaries in ``K_ad`` for each ``C_ad`` of a range (Fig. 10).

    For every ``C_ad`` the sweep of the paper's section 5 (digest 002.5):
    stability on a log ``K_ad`` grid, then each change between neighbours is
    bisected (all at once, vectorised) on the Schur-Cohn test until the
    bracket is ``rtol`` wide, and the dominant pole at the crossing is
    classified from the roots there.

    Parameters
    ----------
    params : RigParameters
    C_ad_N_s_per_m : float or iterable of float
    K_ad_min_N_per_m, K_ad_max_N_per_m : float
        Log-spaced sweep range (both > 0).
    n_grid : int
        Sweep points; crossing pairs closer than one step can be missed.
    rtol : float
        Relative width of the final bracket.
    max_spectral_radius : float, optional
        Level set to trace (1 = the stability boundary; e.g. 0.98 = the
        margin contour).

    Returns
    -------
    list of list of StabilityBoundary
        One list per ``C_ad``, increasing ``K_ad``.
    """
    C = np.atleast_1d(np.asarray(C_ad_N_s_per_m, float))
    if not (0 < K_ad_min_N_per_m < K_ad_max_N_per_m) or n_grid < 2:
        raise ValueError("need 0 < K_ad_min < K_ad_max and n_grid >= 2")
    basis = _cached_basis(params)
    K = np.geomspace(K_ad_min_N_per_m, K_ad_max_N_per_m, n_grid)
    stable = stable_mask(params, K[None, :], C[:, None], max_spectral_radius=max_spectral_radius, basis=basis)
    rows, cols = np.nonzero(stable[:, :-1] != stable[:, 1:])
    out: list[list[StabilityBoundary]] = [[] for _ in C]
    if rows.size == 0:
        return out
    lo, hi = K[cols].copy(), K[cols + 1].copy()
    c_rows = C[rows]
    stable_lo = stable[rows, cols]
    iterations = max(1, math.ceil(math.log2(math.log(K[1] / K[0]) / rtol)))
    for _ in range(iterations):
        mid = np.sqrt(lo * hi)
        s = stable_mask(params, mid, c_rows, max_spectral_radius=max_spectral_radius, basis=basis)
        same = s == stable_lo
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    K_cross = np.sqrt(lo * hi)
    coeffs, _ = characteristic_coefficients(params, K_cross, c_rows, basis)
    roots = _stacked_roots(coeffs.T)
    dom = roots[np.arange(len(roots)), np.argmax(np.abs(roots), axis=1)]
    # A conjugate pair has a clearly non-zero imaginary part; a tiny one is
    # round-off on a real root (same rule as stability_boundaries).
    complex_pair = np.abs(dom.imag) > 1e-7 * np.maximum(np.abs(dom), 1.0)
    for r, k_val, cpx, s_lo in zip(rows, K_cross, complex_pair, stable_lo):
        out[r].append(StabilityBoundary(float(k_val), "complex" if cpx else "real", bool(not s_lo)))
    return out


def _boundary_pair(params: RigParameters, C_ad: float, K_ad_max: float = 1e6) -> tuple[float, float]:
    """First stabilising and first destabilising crossing above it (``nan`` if absent)."""
    found = boundary_curves(params, C_ad, K_ad_max_N_per_m=K_ad_max, n_grid=600)[0]
    b1 = [b.K_ad_N_per_m for b in found if b.becomes_stable]
    b2 = [b.K_ad_N_per_m for b in found if not b.becomes_stable and b1 and b.K_ad_N_per_m > b1[0]]
    return (b1[0] if b1 else math.nan), (b2[0] if b2 else math.nan)


def _direction(delta: float, elasticity: float, words: tuple[str, str] = ("up", "down")) -> str:
    if not math.isfinite(delta):
        return "n/a"
    word = words[0] if delta > 0 else (words[1] if delta < 0 else "none")
    # Table 2's "~no effect" / "very small": say so, but keep the sign.
    return f"{word} (negligible)" if abs(elasticity) < _NEGLIGIBLE_ELASTICITY and word != "none" else word


def sensitivity_table(
    params: RigParameters,
    C_ad_N_s_per_m: float = 15.0,
    *,
    step_rel: float = 0.1,
    parameters: Sequence[str] = ("k", "c", "m", "kf", "cf", "mf", "Kp", "Kd", "tau", "T"),
    K_ad_max_N_per_m: float = 1e6,
) -> list[dict[str, Any]]:
    """How each boundary moves with each rig and leg parameter (Table 2), as rows.

    Every parameter is moved by ``+-step_rel`` (relative) and both boundaries
    are recomputed; the central difference gives the elasticity
    ``(dB / B) / (dp / p)`` of boundary 1, boundary 2 and the stable width
    ``B2 - B1``. Table 2's "no effect" / "very small" is read as
    ``|elasticity| < 0.05`` (less than 0.5 % shift for a 10 % step).

    Parameters
    ----------
    params : RigParameters
        Operating point (e.g. the Fig. 11 point of the profile).
    C_ad_N_s_per_m : float, optional
    step_rel : float, optional
    parameters : sequence of str, optional
        Short names (:data:`OVERRIDE_FIELDS`); Table 2 has the first eight.
    K_ad_max_N_per_m : float, optional
        Sweep limit for the boundaries.

    Returns
    -------
    list of dict
        Keys: ``parameter``, ``field``, ``value``, ``boundary_1_N_per_m``,
        ``boundary_2_N_per_m`` (at the operating point), ``elasticity_boundary_1``,
        ``elasticity_boundary_2``, ``elasticity_width``, ``direction_boundary_1``,
        ``direction_boundary_2`` (``"up"``/``"down"``, with `` (negligible)``
        when ``|elasticity| < 0.05``), ``direction_width`` (``"enlarges"`` /
        ``"shrinks"``, likewise), ``table2`` (the paper's row or
        ``None``) and ``agrees_with_table2`` (``None`` if not in Table 2).
    """
    if not (0 < step_rel < 1):
        raise ValueError("step_rel must be in (0, 1)")
    validate_rig_parameters(params)
    b1, b2 = _boundary_pair(params, C_ad_N_s_per_m, K_ad_max_N_per_m)
    rows = []
    for name in parameters:
        field = OVERRIDE_FIELDS[name]
        value = float(getattr(params, field))
        up = _boundary_pair(params.replace(**{field: value * (1 + step_rel)}), C_ad_N_s_per_m, K_ad_max_N_per_m)
        down = _boundary_pair(params.replace(**{field: value * (1 - step_rel)}), C_ad_N_s_per_m, K_ad_max_N_per_m)
        d1, d2 = up[0] - down[0], up[1] - down[1]
        dw = (up[1] - up[0]) - (down[1] - down[0])
        scale = 2.0 * step_rel
        e1, e2 = d1 / b1 / scale, d2 / b2 / scale
        ew = dw / (b2 - b1) / scale
        dir1, dir2 = _direction(d1, e1), _direction(d2, e2)
        dir_w = _direction(dw, ew, ("enlarges", "shrinks"))
        expected = TABLE2_EXPECTED.get(name)
        agrees = None
        if expected is not None:
            agrees = _agrees(expected, (d1, e1), (d2, e2), (dw, ew))
        rows.append(
            {
                "parameter": name,
                "field": field,
                "value": value,
                "boundary_1_N_per_m": b1,
                "boundary_2_N_per_m": b2,
                "elasticity_boundary_1": e1,
                "elasticity_boundary_2": e2,
                "elasticity_width": ew,
                "direction_boundary_1": dir1,
                "direction_boundary_2": dir2,
                "direction_width": dir_w,
                "table2": list(expected) if expected else None,
                "agrees_with_table2": agrees,
            }
        )
    return rows


def _agrees(expected: tuple[str, str, str], b1: tuple[float, float], b2: tuple[float, float], width: tuple[float, float]) -> bool:
    """Does a computed row match the paper's words (``up``/``down``/``none``/``small`` ...)?"""

    def one(word: str, delta: float, elasticity: float) -> bool:
        if word == "up":
            return delta > 0
        if word == "down":
            return delta < 0
        return abs(elasticity) < _NEGLIGIBLE_ELASTICITY  # "none", "small"

    ok1 = one(expected[0], *b1)
    ok2 = one(expected[1], *b2)
    word = expected[2]
    if word == "enlarges":
        okw = width[0] > 0
    elif word == "shrinks":
        okw = width[0] < 0
    elif word == "shifts up":
        okw = b1[0] > 0 and b2[0] > 0
    else:
        okw = abs(width[1]) < _NEGLIGIBLE_ELASTICITY
    return bool(ok1 and ok2 and okw)

"""Per-patient design of OFAC and fuzzy OFAC gains (seed 000, eqs. 36-38, sec. 4-2 to 4-4).

For a frequency band, :func:`band_optimum` solves eq. 36: maximise the
assistance ratio (eq. 37, the mean point-wise assistance over the band)
subject to

* point-wise assistance ``PA(w) >= 0`` on the band's constraint range,
* the comfort bound ``|(angle Y_a - angle Y_u)/angle Y_u| <= delta`` there,
* the two stability bounds ``alpha < 1 + K_h/K_s`` and
  ``beta < min((B_h - B_s(alpha-1))/K_s, M_h/B_s)``.

Every constraint is convex in ``(alpha, beta)`` at each frequency (the
impedance ``K_a - M_a w^2 + j B_a w`` is affine in the gains; a disc and a
sector of less than pi in the complex plane are convex), so the feasible
set of a band is convex and contains the unassisted point ``(1, 0)``. The
objective is not concave, so the solver is a global one: a grid over a box
that provably contains the feasible set (the pre-image of the disc
``|D_a(jw)| <= |D_u(jw)|`` at the band's ends), zoomed around the best
feasible point level by level. ``PA >= 0`` is checked exactly on the whole
range (``|D_a|^2 - |D_u|^2`` is a quadratic in ``w^2``), the phase bound on
a grid of ``n_phase`` frequencies.

:func:`design` builds the whole schedule: single-band OFAC over
``[0, w_f]`` (the comparison baseline of [31, 32]); the bands
(:func:`frequency_bands`); one rule per band, optimised on the band with its
constraints enforced over the rule's whole membership support, so the
blended gains in a transition satisfy them too (convexity); the integral
admittance shaping baseline (:func:`design_ias`); and the schedule sampled
on at least 200 frequencies with an independent check of eq. 35.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from backend.assist.admittance import (
    OneDofParams,
    alpha_max,
    assisted_coefficients,
    phase_lag_ratio,
    pointwise_assistance,
)
from backend.assist.fuzzy import BAND_NAMES, TskSchedule

__all__ = [
    "InfeasibleBand",
    "BandGains",
    "IasGains",
    "ExoDynamics",
    "TABLE2_EXO",
    "DesignResult",
    "band_optimum",
    "design_ofac",
    "design_ias",
    "frequency_bands",
    "design",
    "check_schedule",
]

# Solver resolution: grid points per axis and zoom levels (each level keeps a
# box of +-2 cells around the best point: 41 -> about 1e-8 of the first box
# after 7 levels).
_GRID_N = 41
_ZOOM_LEVELS = 7
_N_PHASE = 201
# Dense independent check of the phase bound after each solve.
_N_CHECK = 4001
_N_OBJECTIVE = 161
# Fraction of the narrower neighbouring band used as the transition half-width.
_TRANSITION_FRACTION = 0.1


class InfeasibleBand(ValueError):
    """No gains satisfy the constraints of eq. 36 on a band."""


@dataclass(frozen=True)
class BandGains:
    """Optimal gains of one band (or of single-band OFAC)."""

    name: str
    w_lo_rad_s: float
    w_hi_rad_s: float
    alpha: float
    beta: float
    assistance_ratio: float
    constraint_range_rad_s: tuple[float, float]

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "w_lo_rad_s": self.w_lo_rad_s,
            "w_hi_rad_s": self.w_hi_rad_s,
            "alpha": self.alpha,
            "beta": self.beta,
            "assistance_ratio": self.assistance_ratio,
            "constraint_range_rad_s": list(self.constraint_range_rad_s),
        }


@dataclass(frozen=True)
class ExoDynamics:
    """The exoskeleton's own inertia, damping and stiffness about the knee (Table 2: I_e, B_e, K_e)."""

    I_e_kg_m2: float
    B_e_N_m_s_per_rad: float
    K_e_N_m_per_rad: float


#: Table 2 of seed 000, exoskeleton column.
TABLE2_EXO = ExoDynamics(0.012, 0.345, 0.339)


@dataclass(frozen=True)
class IasGains:
    """Integral admittance shaping baseline: virtual compensation of the exo's own dynamics."""

    inertia_comp_kg_m2: float
    damping_comp_N_m_s_per_rad: float
    stiffness_comp_N_m_per_rad: float
    assistance_ratio: float


def _coeffs(params: OneDofParams) -> tuple[float, float, float]:
    return params.M_h_kg_m2, params.B_h_N_m_s_per_rad, params.K_h_N_m_per_rad


def _pa_feasible_exact(mu, bu, ku, ma, ba, ka, lo, hi):
    """``|D_a|^2 <= |D_u|^2`` for every w in [lo, hi]: a quadratic q(u) <= 0 on u in [lo^2, hi^2]."""
    c2 = ma * ma - mu * mu
    c1 = ba * ba - bu * bu - 2.0 * ka * ma + 2.0 * ku * mu
    c0 = ka * ka - ku * ku
    u0, u1 = lo * lo, hi * hi
    q0 = (c2 * u0 + c1) * u0 + c0
    q1 = (c2 * u1 + c1) * u1 + c0
    qmax = np.maximum(q0, q1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        uv = -c1 / (2.0 * c2)
        inside = (c2 < 0) & (uv > u0) & (uv < u1)
        qv = np.where(inside, (c2 * uv + c1) * uv + c0, -np.inf)
    qmax = np.maximum(qmax, qv)
    scale = (ku * ku + (bu * hi) ** 2 + (mu * hi * hi) ** 2)
    return qmax <= 1e-12 * scale


def _linear_constraints(params, lo, hi, delta, margin, w_phase):
    """Rows ``(c0, c)`` with the phase and stability constraints as ``c0 + c . g >= 0``, ``g = (alpha-1, beta)``.

    The phase bound at ``w > 0`` says the assisted impedance ``D_a(jw)`` lies in
    the sector between the angles ``(1 -+ delta) angle D_u``: two half-planes
    (cross products with the sector's edges), linear in the gains because
    ``D_a`` is affine in them. At ``w = 0`` it is the limit
    ``(1 - delta) tau_u K_a <= B_a <= (1 + delta) tau_u K_a``.
    """
    mu, bu, ku = _coeffs(params)
    ks, bs = params.K_s_N_m_per_rad, params.B_s_N_m_s_per_rad
    rows0, rows = [], []
    w = w_phase[w_phase > 0]
    # D_a = (x, y): x = ku - mu w^2 + (-ks) g0 + (bs w^2) g1,  y = bu w + (-bs w) g0 + (-ks w) g1.
    x0, y0 = ku - mu * w * w, bu * w
    xg = np.stack([-ks * np.ones_like(w), bs * w * w], axis=1)
    yg = np.stack([-bs * w, -ks * w], axis=1)
    theta = np.arctan2(y0, x0)
    for th, sign in ((theta * (1.0 - delta), 1.0), (theta * (1.0 + delta), -1.0)):
        c, s = np.cos(th), np.sin(th)
        # sign * (e x D) >= 0: counter-clockwise of the lower edge, clockwise of the upper one.
        rows0.append(sign * (c * y0 - s * x0))
        rows.append(sign * (c[:, None] * yg - s[:, None] * xg))
    if lo == 0.0 and bu > 0:
        tau = bu / ku
        # B_a - (1 - delta) tau K_a >= 0 and (1 + delta) tau K_a - B_a >= 0, with
        # B_a = bu - bs g0 - ks g1 and K_a = ku - ks g0.
        for f, sign in ((1.0 - delta, 1.0), (1.0 + delta, -1.0)):
            rows0.append(np.array([sign * (bu - f * tau * ku)]))
            rows.append(np.array([[sign * (-bs + f * tau * ks), sign * -ks]]))
    # Stability (strict, with an optional margin): M_a, B_a, K_a > margin * (M_h, B_h, K_h).
    eps = 1e-12
    rows0.append(np.array([(1 - margin) * mu - eps * mu, (1 - margin) * bu - eps * max(bu, 1.0), (1 - margin) * ku - eps * ku]))
    rows.append(np.array([[0.0, -bs], [-bs, -ks], [-ks, 0.0]]))
    c0 = np.concatenate(rows0)
    c = np.concatenate(rows)
    norm = np.hypot(c[:, 0], c[:, 1])
    norm[norm == 0] = 1.0
    return c0 / norm, c / norm[:, None]


def _feasible(params, alpha, beta, lo, hi, lin):
    mu, bu, ku = _coeffs(params)
    ma, ba, ka = assisted_coefficients(params, alpha, beta)
    # Strict Routh-Hurwitz, numerically: above 1e-9 of the coefficient's scale
    # (the linear rows below carry the optional margin).
    tiny = 1e-9
    ok = (ma > tiny * mu) & (ba > tiny * max(bu, params.B_s_N_m_s_per_rad, 1e-3)) & (ka > tiny * ku)
    ok &= _pa_feasible_exact(mu, bu, ku, ma, ba, ka, lo, hi)
    idx = np.flatnonzero(ok)
    if idx.size:
        c0, c = lin
        g = np.column_stack([alpha[idx] - 1.0, beta[idx]])
        ok[idx] = (g @ c.T + c0).min(axis=1) >= -1e-15
    return ok


def _objective(params, alpha, beta, w_obj, du_obj):
    ma, ba, ka = assisted_coefficients(params, alpha[:, None], beta[:, None])
    x = ka - ma * w_obj * w_obj
    y = ba * w_obj
    pa = du_obj / np.sqrt(x * x + y * y) - 1.0
    return np.trapezoid(pa, w_obj, axis=1) / (w_obj[-1] - w_obj[0])


def _bounding_box(params: OneDofParams, lo: float, hi: float):
    """Box around the gains with ``|D_a(jw)| <= |D_u(jw)|`` at ``w = hi`` (and ``lo`` if > 0)."""
    mu, bu, ku = _coeffs(params)
    ks, bs = params.K_s_N_m_per_rad, params.B_s_N_m_s_per_rad
    boxes = []
    for w in {hi, lo} - {0.0}:
        # D_a = D_u + J g with g = (alpha - 1, beta): J maps g to (dRe, dIm).
        jac = np.array([[-ks, bs * w * w], [-bs * w, -ks * w]])
        jinv = np.linalg.inv(jac)
        du = np.array([ku - mu * w * w, bu * w])
        r = float(np.hypot(*du))
        centre = -jinv @ du
        half = r * np.sqrt((jinv**2).sum(axis=1))
        boxes.append((centre - half, centre + half))
    g_lo = np.max([b[0] for b in boxes], axis=0)
    g_hi = np.min([b[1] for b in boxes], axis=0)
    a_lo, a_hi = 1.0 + g_lo[0], min(1.0 + g_hi[0], alpha_max(params))
    return a_lo, a_hi, g_lo[1], g_hi[1]


def _denominator_u(params, w):
    mu, bu, ku = _coeffs(params)
    return (ku - mu * w * w) + 1j * bu * w


def _zoom_search(params, lo, hi, lin, w_obj, du_obj, box):
    """Best feasible grid point, zooming ``_ZOOM_LEVELS`` times; ``(None, None, None)`` if none."""

    def search(a_lo, a_hi, b_lo, b_hi, n):
        a = np.linspace(a_lo, a_hi, n)
        b = np.linspace(b_lo, b_hi, n)
        aa, bb = (x.ravel() for x in np.meshgrid(a, b, indexing="ij"))
        # A linear row that holds at the box's four corners holds inside it: drop it.
        c0, c = lin
        corners = np.array([[a_lo - 1, b_lo], [a_lo - 1, b_hi], [a_hi - 1, b_lo], [a_hi - 1, b_hi]])
        active = (corners @ c.T + c0).min(axis=0) < 0
        ok = _feasible(params, aa, bb, lo, hi, (c0[active], c[active]))
        if not ok.any():
            return None
        aa, bb = aa[ok], bb[ok]
        obj = _objective(params, aa, bb, w_obj, du_obj)
        i = int(np.argmax(obj))
        return float(aa[i]), float(bb[i]), float(obj[i]), (a[1] - a[0]), (b[1] - b[0])

    a_lo, a_hi, b_lo, b_hi = box
    best = None
    # The unassisted point is feasible whenever B_h > 0: a safe first candidate.
    if _feasible(params, np.array([1.0]), np.array([0.0]), lo, hi, lin)[0]:
        best = (1.0, 0.0, 0.0, (a_hi - a_lo) / _GRID_N, (b_hi - b_lo) / _GRID_N)
    for n in (_GRID_N, 4 * _GRID_N):
        found = search(a_lo, a_hi, b_lo, b_hi, n)
        if found is not None:
            if best is None or found[2] > best[2]:
                best = found
            break
    if best is None:
        return None, None, None
    for _ in range(_ZOOM_LEVELS):
        a0, b0, _, da, db = best
        found = search(a0 - 2 * da, a0 + 2 * da, b0 - 2 * db, b0 + 2 * db, _GRID_N)
        if found is not None and found[2] >= best[2]:
            best = found
        else:
            best = (a0, b0, best[2], da / 4, db / 4)
    return best[0], best[1], best[2]


def band_optimum(
    params: OneDofParams,
    w_lo_rad_s: float,
    w_hi_rad_s: float,
    delta: float,
    *,
    constraint_range_rad_s: tuple[float, float] | None = None,
    stability_margin: float = 0.0,
    name: str = "band",
) -> BandGains:
    """The gains of eq. 36 maximising the assistance ratio on one band.

    Parameters
    ----------
    params : OneDofParams
    w_lo_rad_s, w_hi_rad_s : float
        The band over which eq. 37 averages the point-wise assistance.
    delta : float
        Comfort bound on the relative phase lag, ``0 <= delta < 0.5`` (the
        phase sector stays convex below 0.5).
    constraint_range_rad_s : (float, float), optional
        Where ``PA >= 0`` and the phase bound must hold (default: the band).
    stability_margin : float
        Require ``M_a, B_a, K_a`` above this fraction of ``M_h, B_h, K_h``
        (default 0: the paper's strict bounds).
    name : str

    Returns
    -------
    BandGains

    Raises
    ------
    InfeasibleBand
        If no gains satisfy the constraints (e.g. an undamped limb, where the
        phase bound cannot hold with a strictly positive ``B_a``).
    ValueError
        For a malformed band or ``delta``.

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> g = band_optimum(TABLE2_PARAMS, 0.0, 3.73, 0.3)
    >>> round(g.alpha, 4), g.assistance_ratio > 0.2
    (1.0031, True)
    """
    if not (math.isfinite(delta) and 0.0 <= delta < 0.5):
        raise ValueError(f"delta must be in [0, 0.5), got {delta!r}")
    lo, hi = constraint_range_rad_s or (w_lo_rad_s, w_hi_rad_s)
    if not (0.0 <= w_lo_rad_s < w_hi_rad_s and math.isfinite(w_hi_rad_s)):
        raise ValueError(f"band must satisfy 0 <= w_lo < w_hi (finite), got [{w_lo_rad_s}, {w_hi_rad_s}]")
    if not (0.0 <= lo <= w_lo_rad_s and hi >= w_hi_rad_s):
        raise ValueError("the constraint range must contain the band")
    w_obj = np.linspace(w_lo_rad_s, w_hi_rad_s, _N_OBJECTIVE)
    du_obj = np.abs(_denominator_u(params, w_obj))
    a_lo, a_hi, b_lo, b_hi = _bounding_box(params, lo, hi)
    w_phase = np.linspace(lo, hi, _N_PHASE)
    w_check = np.linspace(lo, hi, _N_CHECK)
    for _attempt in range(4):
        lin = _linear_constraints(params, lo, hi, delta, stability_margin, w_phase)
        alpha, beta, obj = _zoom_search(params, lo, hi, lin, w_obj, du_obj, (a_lo, a_hi, b_lo, b_hi))
        if alpha is None:
            why = " (the limb has no damping B_h: no strictly stable gains keep the phase bound)" if params.B_h_N_m_s_per_rad == 0 else ""
            raise InfeasibleBand(
                f"{name} band [{w_lo_rad_s:g}, {w_hi_rad_s:g}] rad/s: no gains satisfy PA >= 0, the phase bound "
                f"delta = {delta:g} and both stability bounds{why}"
            )
        # Independent check between the grid frequencies: add the worst ones and solve again.
        ph = phase_lag_ratio(params, w_check, alpha, beta)
        bad = w_check[ph > delta]
        if bad.size == 0:
            break
        w_phase = np.unique(np.concatenate([w_phase, bad]))
    return BandGains(name, float(w_lo_rad_s), float(w_hi_rad_s), alpha, beta, obj, (float(lo), float(hi)))


def design_ofac(params: OneDofParams, w_f_rad_s: float, delta: float, **kw) -> BandGains:
    """Single-band OFAC of [31, 32]: eq. 36 over the whole ``[0, w_f]``."""
    return band_optimum(params, 0.0, w_f_rad_s, delta, name="ofac", **kw)


def design_ias(params: OneDofParams, exo: ExoDynamics, w_f_rad_s: float, delta: float, n: int = 9) -> IasGains:
    """Integral admittance shaping baseline, reduced to what the digest allows.

    The digest gives no controller of [29, 30]. Implemented here: the exo,
    rigidly worn and torque controlled, feeds back virtual negative inertia,
    damping and stiffness (``m_v, b_v, k_v``) up to its own ``I_e, B_e, K_e``
    (beyond that the worn exo is no longer passive, the coupled-stability
    condition of IAS). Its assistance is measured against the worn but
    unpowered exo, with the same objective, ``PA >= 0`` and phase bound as
    OFAC, on a grid of ``n`` values per parameter.
    """
    worn = OneDofParams(
        params.M_h_kg_m2 + exo.I_e_kg_m2,
        params.B_h_N_m_s_per_rad + exo.B_e_N_m_s_per_rad,
        params.K_h_N_m_per_rad + exo.K_e_N_m_per_rad,
        1.0,
        0.0,
    )
    w = np.linspace(0.0, w_f_rad_s, _N_OBJECTIVE)
    f = np.linspace(0.0, 1.0, n)
    fm, fb, fk = (x.ravel() for x in np.meshgrid(f, f, f, indexing="ij"))
    m = worn.M_h_kg_m2 - fm * exo.I_e_kg_m2
    b = worn.B_h_N_m_s_per_rad - fb * exo.B_e_N_m_s_per_rad
    k = worn.K_h_N_m_per_rad - fk * exo.K_e_N_m_per_rad
    du = np.abs((worn.K_h_N_m_per_rad - worn.M_h_kg_m2 * w**2) + 1j * worn.B_h_N_m_s_per_rad * w)
    da = np.abs((k[:, None] - m[:, None] * w**2) + 1j * b[:, None] * w)
    pa = du / da - 1.0
    lag_u = np.arctan2(worn.B_h_N_m_s_per_rad * w, worn.K_h_N_m_per_rad - worn.M_h_kg_m2 * w**2)
    lag_a = np.arctan2(b[:, None] * w, k[:, None] - m[:, None] * w**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        ph = np.abs((lag_a - lag_u) / lag_u)[:, 1:]
    ok = (pa.min(axis=1) >= 0) & (ph.max(axis=1) <= delta)
    obj = np.where(ok, np.trapezoid(pa, w, axis=1) / w_f_rad_s, -np.inf)
    i = int(np.argmax(obj))
    return IasGains(float(fm[i] * exo.I_e_kg_m2), float(fb[i] * exo.B_e_N_m_s_per_rad), float(fk[i] * exo.K_e_N_m_per_rad), float(obj[i]))


def frequency_bands(params: OneDofParams, w_f_rad_s: float) -> tuple[float, ...]:
    """Band edges ``(0, ..., w_f)`` for this patient: slow, normal, fast.

    The paper's bands for Table 2 are [0, 3.73], [3.73, 3.98], [3.98, 10]
    rad/s and it places the best assistance "near the body's natural
    frequency" without a rule. The rule chosen here (documented choice, per
    patient): the normal band ends at the damped natural frequency
    ``w_d = sqrt(w_n^2 - sigma^2)`` and starts ``sigma/2`` below it, with
    ``sigma = B_h/(2 M_h)`` the decay rate (half of the half-power
    bandwidth). For Table 2 this gives 3.731 and 3.989 rad/s. Bands
    narrower than 1 % of ``w_f`` are merged; an overdamped limb, or one
    whose normal band lies above ``w_f``, gets fewer bands.

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> [round(e, 2) for e in frequency_bands(TABLE2_PARAMS, 10.0)]
    [0.0, 3.73, 3.99, 10.0]
    """
    if not (math.isfinite(w_f_rad_s) and w_f_rad_s > 0):
        raise ValueError(f"w_f must be a positive finite frequency, got {w_f_rad_s!r}")
    sigma = params.B_h_N_m_s_per_rad / (2.0 * params.M_h_kg_m2)
    wn = params.natural_frequency_rad_s
    inner: list[float] = []
    if sigma < wn:
        wd = math.sqrt(wn * wn - sigma * sigma)
        inner = [wd - sigma / 2.0, wd]
    min_width = 0.01 * w_f_rad_s
    edges = [0.0]
    for e in inner:
        if e - edges[-1] >= min_width and w_f_rad_s - e >= min_width:
            edges.append(e)
    edges.append(float(w_f_rad_s))
    return tuple(edges)


@dataclass
class DesignResult:
    """Everything :func:`design` computed; :meth:`to_json` is the CLI contract."""

    params: OneDofParams
    w_f_rad_s: float
    delta: float
    bands: list[BandGains]
    ofac: BandGains
    ias: IasGains | None
    schedule: TskSchedule
    schedule_w_rad_s: np.ndarray
    schedule_alpha: np.ndarray
    schedule_beta: np.ndarray
    schedule_pointwise_assistance: np.ndarray
    schedule_phase_ratio: np.ndarray
    assistance_ratio_ofac: float
    assistance_ratio_fuzzy: float
    design_time_s: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def worst_pointwise_assistance(self) -> float:
        return float(np.min(self.schedule_pointwise_assistance))

    @property
    def worst_phase_ratio(self) -> float:
        return float(np.max(self.schedule_phase_ratio))

    def as_dict(self) -> dict:
        return {
            "bands": [
                {"name": b.name, "w_lo_rad_s": b.w_lo_rad_s, "w_hi_rad_s": b.w_hi_rad_s, "alpha": b.alpha, "beta": b.beta,
                 "assistance_ratio": b.assistance_ratio}
                for b in self.bands
            ],
            "ofac": {"alpha": self.ofac.alpha, "beta": self.ofac.beta},
            "schedule": {
                "w_rad_s": self.schedule_w_rad_s.tolist(),
                "alpha": self.schedule_alpha.tolist(),
                "beta": self.schedule_beta.tolist(),
            },
            "assistance_ratio": {
                "ofac": self.assistance_ratio_ofac,
                "fuzzy_ofac": self.assistance_ratio_fuzzy,
                **({"ias": self.ias.assistance_ratio} if self.ias else {}),
            },
            "worst_pointwise_assistance": self.worst_pointwise_assistance,
            "worst_phase_ratio": self.worst_phase_ratio,
            "delta": self.delta,
            "w_f_rad_s": self.w_f_rad_s,
            "membership": self.schedule.as_dict(),
            "ias": None if self.ias is None else {
                "inertia_comp_kg_m2": self.ias.inertia_comp_kg_m2,
                "damping_comp_N_m_s_per_rad": self.ias.damping_comp_N_m_s_per_rad,
                "stiffness_comp_N_m_per_rad": self.ias.stiffness_comp_N_m_per_rad,
            },
            "stability_bounds": {"alpha_max": alpha_max(self.params)},
            "params": self.params.as_dict(),
            "design_time_s": self.design_time_s,
        }

    def to_json(self) -> str:
        """The result as JSON (no NaN/Inf)."""
        return json.dumps(self.as_dict(), allow_nan=False)


def check_schedule(params: OneDofParams, schedule: TskSchedule, w_rad_s, delta: float):
    """Evaluate the schedule's gains at each frequency and eq. 35 there.

    Returns ``(alpha, beta, PA, phase_ratio, stable)`` arrays over ``w_rad_s``
    (``stable``: ``M_a, B_a, K_a > 0``).
    """
    w = np.asarray(w_rad_s, dtype=float)
    a, b = schedule.evaluate(w)
    pa = pointwise_assistance(params, w, a, b)
    ph = phase_lag_ratio(params, w, a, b)
    m, bb, k = assisted_coefficients(params, a, b)
    return a, b, pa, ph, (m > 0) & (bb > 0) & (k > 0)


def design(
    params: OneDofParams,
    w_f_rad_s: float = 10.0,
    delta: float = 0.3,
    *,
    edges_rad_s: tuple[float, ...] | None = None,
    exo: ExoDynamics | None = TABLE2_EXO,
    n_schedule: int = 401,
    stability_margin: float = 0.0,
) -> DesignResult:
    """Design single-band OFAC, the fuzzy OFAC schedule and the IAS baseline for one patient.

    Parameters
    ----------
    params : OneDofParams
    w_f_rad_s : float
        Top of the design range ``[0, w_f]``.
    delta : float
        Comfort bound of eq. 36.
    edges_rad_s : tuple of float, optional
        Band edges including 0 and ``w_f`` (default :func:`frequency_bands`).
    exo : ExoDynamics or None
        For the IAS baseline (None: skip it).
    n_schedule : int
        Frequencies at which the schedule is sampled and checked (>= 200).
    stability_margin : float
        See :func:`band_optimum`.

    Returns
    -------
    DesignResult

    Raises
    ------
    InfeasibleBand, ValueError

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> r = design(TABLE2_PARAMS, 10.0, 0.3)
    >>> [b.name for b in r.bands], r.assistance_ratio_fuzzy > r.assistance_ratio_ofac > 0
    (['slow', 'normal', 'fast'], True)
    """
    t0 = time.perf_counter()
    if n_schedule < 200:
        raise ValueError("sample the schedule on at least 200 frequencies")
    edges = tuple(float(e) for e in (edges_rad_s or frequency_bands(params, w_f_rad_s)))
    if len(edges) < 2 or edges[0] != 0.0 or abs(edges[-1] - w_f_rad_s) > 1e-12 * w_f_rad_s:
        raise ValueError(f"band edges must run from 0 to w_f = {w_f_rad_s:g}, got {edges}")
    if any(b <= a for a, b in zip(edges, edges[1:])):
        raise ValueError(f"band edges must be strictly increasing, got {edges}")
    n_bands = len(edges) - 1
    widths = [b - a for a, b in zip(edges, edges[1:])]
    halves = tuple(_TRANSITION_FRACTION * min(widths[j], widths[j + 1]) for j in range(n_bands - 1))
    names = BAND_NAMES.get(n_bands, tuple(f"band{i}" for i in range(n_bands)))
    ofac = design_ofac(params, w_f_rad_s, delta, stability_margin=stability_margin)
    shell = TskSchedule(edges, halves, (1.0,) * n_bands, (0.0,) * n_bands)
    bands = []
    for i in range(n_bands):
        bands.append(
            band_optimum(params, edges[i], edges[i + 1], delta, constraint_range_rad_s=shell.support(i),
                         stability_margin=stability_margin, name=names[i])
        )
    schedule = TskSchedule(edges, halves, tuple(b.alpha for b in bands), tuple(b.beta for b in bands))
    w = np.unique(np.concatenate([np.linspace(0.0, w_f_rad_s, n_schedule), np.asarray(edges)]))
    a, b, pa, ph, _ = check_schedule(params, schedule, w, delta)
    wd = np.linspace(0.0, w_f_rad_s, 4001)
    ad, bd, pad, _, _ = check_schedule(params, schedule, wd, delta)
    fuzzy_ratio = float(np.trapezoid(pad, wd) / w_f_rad_s)
    ofac_ratio = float(np.trapezoid(pointwise_assistance(params, wd, ofac.alpha, ofac.beta), wd) / w_f_rad_s)
    ias = design_ias(params, exo, w_f_rad_s, delta) if exo is not None else None
    return DesignResult(
        params, float(w_f_rad_s), float(delta), bands, ofac, ias, schedule, w, a, b, pa, ph,
        ofac_ratio, fuzzy_ratio, time.perf_counter() - t0,
    )

"""Where the fuzzy OFAC gains may lie: the feasible (alpha, beta) set of eq. 36 per band (seed 000).

For one band of the schedule, the gains that satisfy eq. 36 on the band's
constraint range (the rule's membership support, as :func:`backend.assist.design.design`
enforces it) form a convex set of the (alpha, beta) plane:

* ``PA(w) >= 0`` (eq. 38): ``|D_a(jw)| <= |D_u(jw)|``, a disc at each frequency
  whose circle passes through the unassisted point ``(1, 0)``;
* the comfort bound on the relative phase lag: two half-planes per frequency;
* the two stability bounds (Routh-Hurwitz on eq. 35): half-planes.

:func:`band_region` samples its boundary as a closed polygon (rays cast from
an interior point, bisected against the design's own feasibility test), so the
therapist can see where the designed point lies within it.
:func:`feasible_regions` does so for every band of a design and adds the
designed rule and the fuzzy schedule's path across the band's frequencies.

The live assistance change scales the schedule about the unassisted point:
``alpha' = 1 + s (alpha - 1)``, ``beta' = s beta`` (:func:`scaled_schedule`).
The set being convex and containing ``(1, 0)``, the scales that keep a rule
inside form an interval ``[0, s_max]``; :func:`max_assist_scale` bisects for
``s_max`` with the same checks the controller runs before a session
(:func:`backend.assist.controller.check_schedule_gains`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from backend.assist.admittance import OneDofParams
from backend.assist.controller import check_gains, check_schedule_gains
from backend.assist.design import BandGains, DesignResult, _bounding_box, _feasible, _linear_constraints
from backend.assist.fuzzy import TskSchedule

__all__ = [
    "BandRegion",
    "band_region",
    "feasible_regions",
    "inside_band",
    "scaled_gains",
    "scaled_schedule",
    "max_assist_scale",
    "scaled_design_passes",
]

#: Rays cast to the boundary (besides those through the designed and the unassisted point).
N_BOUNDARY = 96
#: Frequencies of the phase bound: those :func:`check_gains` checks a band on.
N_PHASE = 2001
#: Points of the schedule's path across a band.
N_PATH = 61
# Bisection steps on each ray: 2^-40 of the box, far below any drawable difference.
_BISECT_STEPS = 40
# Grid per axis that finds the set's interior in its bounding box, and its phase frequencies.
_GRID_N = 41
_N_PHASE_COARSE = 201


@dataclass(frozen=True)
class BandRegion:
    """The feasible (alpha, beta) set of one band and the schedule's gains in it.

    Attributes
    ----------
    name : str
        The rule's name (slow, normal, fast ...).
    w_lo_rad_s, w_hi_rad_s : float
        The band.
    constraint_range_rad_s : (float, float)
        Where eq. 36 is enforced for this rule (its membership support).
    boundary_alpha, boundary_beta : tuple of float
        The set's boundary, counter-clockwise, closed (first point not repeated).
    designed_alpha, designed_beta : float
        The rule's designed gains.
    path_w_rad_s, path_alpha, path_beta : tuple of float
        The fuzzy schedule's gains at frequencies across the constraint range
        (constant inside the band, a blend with the neighbour's rule in a transition).
    alpha_max : float
        The stiffness bound ``1 + K_h/K_s``.
    """

    name: str
    w_lo_rad_s: float
    w_hi_rad_s: float
    constraint_range_rad_s: tuple[float, float]
    boundary_alpha: tuple[float, ...]
    boundary_beta: tuple[float, ...]
    designed_alpha: float
    designed_beta: float
    path_w_rad_s: tuple[float, ...]
    path_alpha: tuple[float, ...]
    path_beta: tuple[float, ...]
    alpha_max: float

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "w_lo_rad_s": self.w_lo_rad_s,
            "w_hi_rad_s": self.w_hi_rad_s,
            "constraint_range_rad_s": list(self.constraint_range_rad_s),
            "boundary": {"alpha": list(self.boundary_alpha), "beta": list(self.boundary_beta)},
            "designed": {"alpha": self.designed_alpha, "beta": self.designed_beta},
            "unassisted": {"alpha": 1.0, "beta": 0.0},
            "schedule_path": {"w_rad_s": list(self.path_w_rad_s), "alpha": list(self.path_alpha), "beta": list(self.path_beta)},
            "alpha_max": self.alpha_max,
        }


def inside_band(params: OneDofParams, alpha: float, beta: float, constraint_range_rad_s: tuple[float, float], delta: float) -> bool:
    """Whether ``(alpha, beta)`` satisfies eq. 36 on the range (the controller's own check).

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> inside_band(TABLE2_PARAMS, 1.0, 0.0, (0.0, 10.0), 0.3), inside_band(TABLE2_PARAMS, 1.05, 0.0, (0.0, 10.0), 0.3)
    (True, False)
    """
    return check_gains(params, float(alpha), float(beta), band_rad_s=tuple(constraint_range_rad_s), delta=delta).ok


def band_region(
    params: OneDofParams,
    constraint_range_rad_s: tuple[float, float],
    delta: float,
    *,
    designed: tuple[float, float] | None = None,
    n_boundary: int = N_BOUNDARY,
) -> tuple[np.ndarray, np.ndarray]:
    """The boundary of eq. 36's feasible set on one range, as a closed polygon.

    Parameters
    ----------
    params : OneDofParams
    constraint_range_rad_s : (float, float)
        Where ``PA >= 0``, the comfort bound and stability must hold.
    delta : float
        The comfort bound.
    designed : (float, float), optional
        Gains known to be feasible (the band's optimum): a ray goes through
        them, so they lie on the drawn boundary when they lie on the set's.
    n_boundary : int
        Rays cast from the interior.

    Returns
    -------
    alpha, beta : ndarray
        Boundary points, counter-clockwise in the (normalised) plane; every
        point passes the design's feasibility test (an inner polygon of the set).

    Raises
    ------
    ValueError
        If no interior is found (e.g. ``delta = 0`` or an undamped limb: the set
        is the single unassisted point or empty).
    """
    lo, hi = (float(v) for v in constraint_range_rad_s)
    lin = _linear_constraints(params, lo, hi, delta, 0.0, np.linspace(lo, hi, N_PHASE))
    # The grid search for the interior needs no dense phase grid: what it finds is checked again.
    lin_coarse = _linear_constraints(params, lo, hi, delta, 0.0, np.linspace(lo, hi, _N_PHASE_COARSE))

    def feasible(a, b, rows=lin):
        return _feasible(params, np.asarray(a, float), np.asarray(b, float), lo, hi, rows)

    # The box holds every gain with PA >= 0 at the range's ends: a superset of the set.
    a_lo, a_hi, b_lo, b_hi = _bounding_box(params, lo, hi)
    box_span = (a_hi - a_lo, b_hi - b_lo)
    known = [(1.0, 0.0)] + ([designed] if designed is not None else [])
    pts = np.array(known, dtype=float)
    for _level in range(2):  # the whole box, then the found points' own box (a thin set)
        aa, bb = (x.ravel() for x in np.meshgrid(np.linspace(a_lo, a_hi, _GRID_N), np.linspace(b_lo, b_hi, _GRID_N), indexing="ij"))
        ok = feasible(aa, bb, lin_coarse)
        ok[ok] = feasible(aa[ok], bb[ok])
        pts = np.vstack([pts, np.column_stack([aa[ok], bb[ok]])])
        da, db = (a_hi - a_lo) / (_GRID_N - 1), (b_hi - b_lo) / (_GRID_N - 1)
        a_lo, a_hi = pts[:, 0].min() - da, pts[:, 0].max() + da
        b_lo, b_hi = pts[:, 1].min() - db, pts[:, 1].max() + db
    # The mean of points of a convex set lies in it; strictly inside unless they all
    # lie on one edge, which the grid's interior points rule out.
    centre = pts.mean(axis=0)
    scale = np.array([max(np.ptp(pts[:, 0]), 1e-12), max(np.ptp(pts[:, 1]), 1e-12)])
    if not feasible([centre[0]], [centre[1]])[0] or len(pts) <= len(known):
        raise ValueError(f"eq. 36 leaves no interior on [{lo:g}, {hi:g}] rad/s with delta = {delta:g}")
    theta = np.linspace(0.0, 2.0 * np.pi, n_boundary, endpoint=False)
    for a, b in known:  # rays through the known points: they become vertices
        d = (np.array([a, b]) - centre) / scale
        if np.hypot(*d) > 0:
            theta = np.append(theta, math.atan2(d[1], d[0]) % (2 * np.pi))
    theta = np.unique(theta)
    u = np.column_stack([np.cos(theta), np.sin(theta)]) * scale  # directions in gain units
    # Far enough to leave the box on every ray (outside the box: infeasible).
    t_out = np.full(theta.size, 4.0 * (np.hypot(a_hi - a_lo, b_hi - b_lo) / scale.min() + 1.0))
    t_in = np.zeros(theta.size)
    for _ in range(_BISECT_STEPS + int(math.log2(max(t_out[0], 2.0)))):
        t = 0.5 * (t_in + t_out)
        ok = feasible(centre[0] + t * u[:, 0], centre[1] + t * u[:, 1])
        t_in = np.where(ok, t, t_in)
        t_out = np.where(ok, t_out, t)
    alpha, beta = centre[0] + t_in * u[:, 0], centre[1] + t_in * u[:, 1]
    # A set too thin to draw (delta -> 0 leaves the unassisted point only).
    if np.ptp(alpha) < 1e-9 * box_span[0] or np.ptp(beta) < 1e-9 * box_span[1]:
        raise ValueError(f"eq. 36 leaves no interior on [{lo:g}, {hi:g}] rad/s with delta = {delta:g}")
    return alpha, beta


def _path(schedule: TskSchedule, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = np.linspace(lo, hi, N_PATH)
    a, b = schedule.evaluate(w)
    return w, a, b


def feasible_regions(result: DesignResult, *, n_boundary: int = N_BOUNDARY) -> list[BandRegion]:
    """The feasible set of every band of a design, with its rule and the schedule's path.

    Parameters
    ----------
    result : DesignResult
        From :func:`backend.assist.design.design`.
    n_boundary : int

    Returns
    -------
    list of BandRegion
        One per band, in the schedule's order.

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> from backend.assist.design import design
    >>> regions = feasible_regions(design(TABLE2_PARAMS, 10.0, 0.3))
    >>> [r.name for r in regions], all(len(r.boundary_alpha) > 90 for r in regions)
    (['slow', 'normal', 'fast'], True)
    """
    from backend.assist.admittance import alpha_max

    out = []
    for band in result.bands:
        out.append(_region(result.params, band, result.delta, result.schedule, n_boundary, alpha_max(result.params)))
    return out


def _region(params, band: BandGains, delta, schedule, n_boundary, a_max) -> BandRegion:
    lo, hi = band.constraint_range_rad_s
    a, b = band_region(params, (lo, hi), delta, designed=(band.alpha, band.beta), n_boundary=n_boundary)
    w, pa, pb = _path(schedule, lo, hi)
    return BandRegion(
        band.name, band.w_lo_rad_s, band.w_hi_rad_s, (lo, hi), tuple(map(float, a)), tuple(map(float, b)),
        float(band.alpha), float(band.beta), tuple(map(float, w)), tuple(map(float, pa)), tuple(map(float, pb)), a_max,
    )


def scaled_gains(alpha: float, beta: float, scale: float) -> tuple[float, float]:
    """Gains scaled about the unassisted point: ``(1 + s (alpha - 1), s beta)``.

    ``s = 0`` is no assistance (the exoskeleton follows the knee), ``s = 1`` the design.

    Examples
    --------
    >>> scaled_gains(1.2, 0.05, 0.5)
    (1.1, 0.025)
    """
    return 1.0 + scale * (alpha - 1.0), scale * beta


def scaled_schedule(schedule: TskSchedule, scale: float) -> TskSchedule:
    """The schedule with every rule scaled by :func:`scaled_gains` (same bands and memberships)."""
    rules = [scaled_gains(a, b, scale) for a, b in zip(schedule.alpha, schedule.beta)]
    return TskSchedule(schedule.edges_rad_s, schedule.half_widths_rad_s, tuple(r[0] for r in rules), tuple(r[1] for r in rules))


def scaled_design_passes(params: OneDofParams, schedule: TskSchedule, fallback: tuple[float, float], delta: float,
                         w_f: float, scale: float) -> bool:
    """Whether the schedule and the fallback gains, scaled by ``scale``, pass the controller's checks of eq. 36."""
    if not check_schedule_gains(params, scaled_schedule(schedule, scale), delta, w_f).ok:
        return False
    a, b = scaled_gains(*fallback, scale)
    return check_gains(params, a, b, band_rad_s=(0.0, w_f), delta=delta).ok


def max_assist_scale(
    params: OneDofParams,
    schedule: TskSchedule,
    fallback_gains: tuple[float, float],
    delta: float,
    w_f_rad_s: float,
    *,
    upper: float = 2.0,
    step: float = 0.01,
) -> float:
    """The largest scale, on a grid of ``step``, at which the scaled schedule and fallback pass eq. 36.

    Parameters
    ----------
    params : OneDofParams
    schedule : TskSchedule
        The design's (unscaled) schedule.
    fallback_gains : (float, float)
        Single-band OFAC, used while the movement frequency is unknown.
    delta, w_f_rad_s : float
        The comfort bound and the design range.
    upper : float
        The largest scale considered.
    step : float
        The answer is a multiple of ``step`` (so it can be typed back as is).

    Returns
    -------
    float
        In ``[0, upper]``; 0 means only the unassisted point passes.

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> from backend.assist.design import design
    >>> r = design(TABLE2_PARAMS, 10.0, 0.3)
    >>> max_assist_scale(TABLE2_PARAMS, r.schedule, (r.ofac.alpha, r.ofac.beta), 0.3, 10.0)  # the design sits on the edge
    1.0
    """
    n_hi = int(math.floor(upper / step + 1e-9))
    ok = lambda n: scaled_design_passes(params, schedule, fallback_gains, delta, w_f_rad_s, n * step)  # noqa: E731
    if ok(n_hi):
        return round(n_hi * step, 10)
    lo, hi = 0, n_hi  # ok(lo), not ok(hi): an interval by convexity
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return round(lo * step, 10)

"""A running knee session's assistance raised or lowered, checked by eq. 36 (seed 000).

The therapist changes two things live:

* ``assist_scale`` ``s``: every rule of the fuzzy schedule (and the single-band
  fallback) scaled about the unassisted point, ``alpha' = 1 + s (alpha - 1)``,
  ``beta' = s beta``. 0 is no assistance, 1 the design.
* ``delta``: the comfort bound; the schedule is designed again for it, as at a
  session's start (the bands depend on the limb and ``w_f`` only, so they stay).

:func:`check_live_assist` answers whether a setting passes the same checks the
controller runs before a session (eq. 36 per rule on its membership support,
the blended schedule on ``[0, w_f]``, the fallback on ``[0, w_f]``), and if not,
the nearest setting that does: the same ``delta`` with the largest scale that
passes, on a 0.01 grid (the feasible scales are an interval ``[0, s_max]``, the
set being convex and containing the unassisted point). Pure computation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from backend.assist.admittance import OneDofParams
from backend.assist.design import InfeasibleBand, design
from backend.assist.feasible_set import scaled_design_passes, feasible_regions, max_assist_scale, scaled_gains, scaled_schedule

__all__ = ["SCALE_STEP", "LiveAssistVerdict", "check_live_assist", "law_gains", "current_assist"]

#: The grid of the nearest feasible scale (what the therapist can type back as is).
SCALE_STEP = 0.01
#: The largest scale looked at for the nearest setting (the schema's own bound).
MAX_SCALE = 2.0


@dataclass(frozen=True)
class LiveAssistVerdict:
    """Verdict of :func:`check_live_assist`.

    Attributes
    ----------
    ok : bool
    reason : str
        Why not (the controller check's words), or that it passes.
    assist_scale, delta : float
        The setting asked for.
    max_assist_scale : float or None
        The largest scale that passes at this ``delta`` (None: no design).
    nearest : dict or None
        Refused: ``{"assist_scale", "delta"}`` of the nearest setting that passes.
    law_gains : dict or None
        Accepted: what :meth:`backend.session.knee_law.KneeExoLaw.set_gains` takes
        (and the recording's ``gain_change`` event keeps).
    """

    ok: bool
    reason: str
    assist_scale: float
    delta: float
    max_assist_scale: float | None
    nearest: dict | None
    law_gains: dict | None


def law_gains(schedule, fallback_gains: tuple[float, float], *, assist_scale: float, delta: float) -> dict:
    """The law's gains for a design scaled by ``assist_scale``: scaled rules and fallback, plain floats.

    Examples
    --------
    >>> from backend.assist.fuzzy import TskSchedule
    >>> s = TskSchedule((0.0, 10.0), (), (1.2,), (0.04,))
    >>> law_gains(s, (1.1, 0.02), assist_scale=0.5, delta=0.3)
    {'assist_scale': 0.5, 'delta': 0.3, 'rule_alpha': [1.1], 'rule_beta': [0.02], 'fallback_alpha': 1.05, 'fallback_beta': 0.01}
    """
    scaled = scaled_schedule(schedule, assist_scale)
    fa, fb = scaled_gains(*fallback_gains, assist_scale)
    return {
        "assist_scale": float(assist_scale),
        "delta": float(delta),
        "rule_alpha": [float(a) for a in scaled.alpha],
        "rule_beta": [float(b) for b in scaled.beta],
        "fallback_alpha": float(fa),
        "fallback_beta": float(fb),
    }


def check_live_assist(params: OneDofParams, w_f_rad_s: float, *, delta: float, assist_scale: float) -> LiveAssistVerdict:
    """Check a live assistance setting against eq. 36; the nearest one that passes if it does not.

    Parameters
    ----------
    params : OneDofParams
        The patient's 1-DOF knee model the session was designed for.
    w_f_rad_s : float
        The session's design range.
    delta : float
        The comfort bound asked for (the schedule is designed for it).
    assist_scale : float
        The scale asked for.

    Returns
    -------
    LiveAssistVerdict

    Examples
    --------
    >>> from backend.assist.controller import knee_design_params
    >>> p = knee_design_params()
    >>> check_live_assist(p, 10.0, delta=0.3, assist_scale=0.8).ok
    True
    >>> v = check_live_assist(p, 10.0, delta=0.3, assist_scale=1.5)
    >>> v.ok, v.nearest
    (False, {'assist_scale': 1.0, 'delta': 0.3})
    """
    if not (math.isfinite(assist_scale) and assist_scale >= 0):
        raise ValueError(f"assist_scale must be a finite number >= 0, got {assist_scale!r}")
    try:
        result = design(params, w_f_rad_s, delta, exo=None)
    except InfeasibleBand as exc:
        return LiveAssistVerdict(False, str(exc), assist_scale, delta, None, None, None)
    fallback = (result.ofac.alpha, result.ofac.beta)
    if scaled_design_passes(params, result.schedule, fallback, delta, w_f_rad_s, assist_scale):
        gains = law_gains(result.schedule, fallback, assist_scale=assist_scale, delta=delta)
        return LiveAssistVerdict(True, "assistance inside eq. 36 on every band", assist_scale, delta, None, None, gains)
    s_max = max_assist_scale(params, result.schedule, fallback, delta, w_f_rad_s, upper=MAX_SCALE, step=SCALE_STEP)
    reason = (
        f"Assistance {assist_scale * 100:.0f} % of the design at delta = {delta:g} leaves the feasible set of eq. 36 "
        f"(the most that stays inside is {s_max * 100:.0f} %)"
    )
    return LiveAssistVerdict(False, reason, assist_scale, delta, s_max, {"assist_scale": s_max, "delta": float(delta)}, None)


def current_assist(params: OneDofParams, w_f_rad_s: float, *, delta: float, assist_scale: float) -> dict:
    """What the live page draws: the design at ``delta``, its feasible sets and the gains in use.

    Returns
    -------
    dict
        ``delta``, ``assist_scale``, ``max_assist_scale``, ``w_f_rad_s``,
        ``bands`` (name, band, designed ``alpha``/``beta``, ``assistance_ratio``),
        ``ofac``, ``assistance_ratio``, ``feasible_sets``
        (:meth:`backend.assist.feasible_set.BandRegion.as_dict`, each with the
        scaled rule as ``current``) and ``natural_frequency_rad_s``.

    Raises
    ------
    backend.assist.design.InfeasibleBand
    """
    result = design(params, w_f_rad_s, delta, exo=None)
    fallback = (result.ofac.alpha, result.ofac.beta)
    s_max = max_assist_scale(params, result.schedule, fallback, delta, w_f_rad_s, upper=MAX_SCALE, step=SCALE_STEP)
    full = result.as_dict()
    regions = []
    for region in feasible_regions(result):
        d = region.as_dict()
        a, b = scaled_gains(region.designed_alpha, region.designed_beta, assist_scale)
        d["current"] = {"alpha": a, "beta": b}
        regions.append(d)
    return {
        "delta": float(delta),
        "assist_scale": float(assist_scale),
        "max_assist_scale": s_max,
        "w_f_rad_s": float(w_f_rad_s),
        "bands": full["bands"],
        "ofac": full["ofac"],
        "assistance_ratio": full["assistance_ratio"],
        "feasible_sets": regions,
        "natural_frequency_rad_s": params.natural_frequency_rad_s,
    }

"""HTTP API of the knee exoskeleton's assistance design (seed 000): ``/api/assist/...``.

Include it in the app with::

    from backend.assist.views import router as assist_router
    app.include_router(assist_router)

``GET /api/sessions/{id}/assist`` returns what a knee session was started
with: its settings and the design checked at start (bands with their gains,
single-band OFAC, assistance ratios), so the live page can show the band the
estimated frequency is in.

With ``?feasible_set=true`` it adds an active-assisted session's design at its
current comfort bound, with the feasible (alpha, beta) set of eq. 36 per band,
the designed rule, the schedule's path and the gains in use at the current
assistance scale (:func:`backend.assist.live.current_assist`).

``POST /api/assist/design`` runs :func:`backend.assist.design.design` for one
patient (the 1-DOF model of eq. 33-35 in the knee's own coordinates) in the
compute pool, and adds what the design page draws: the integral admittance
``|Y(jw)|`` and its phase for the unassisted limb (eq. 33), single-band OFAC
and fuzzy OFAC (eq. 35 with the gains the schedule gives at each frequency),
the point-wise assistance ratio (eq. 38) of both, on a frequency grid, and the
feasible set of every band (:func:`backend.assist.feasible_set.feasible_regions`).
With ``device_id`` the model is that device's knee, as a session on it would
be designed. Infeasible input (a band without gains, a model that is not a
limb) is a 422 with the design's own message.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.orm import Session as DbSession

from backend.auth.dependencies import get_db, require_role
from backend.compute import ComputePool, ComputeUnavailable
from backend.patient.service import PatientNotFound
from backend.session.service import visible_session_record
from backend.user.models import ROLES, User

__all__ = ["router", "session_router", "DesignRequest", "design_job", "feasible_set_job", "bode_curves"]

# For anyone logged in: the design shows no patient data.
router = APIRouter(prefix="/api/assist", tags=["assist"], dependencies=[Depends(require_role(*ROLES))])
# A session's design is the patient's: the session's access rules.
session_router = APIRouter(prefix="/api/sessions", tags=["assist"])
anyone = require_role(*ROLES)

#: Most grid frequencies a request may ask for.
MAX_GRID_POINTS = 5000


class DesignRequest(BaseModel):
    """A patient's 1-DOF knee model and the design range; defaults are seed 000's Table 2."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    # Lower bounds well below any limb (they keep the design's numbers finite).
    I_h_kg_m2: float = Field(default=3.38, ge=1e-4, le=1e3, description="limb inertia about the knee [kg m^2]")
    B_h_N_m_s_per_rad: float = Field(default=3.5, ge=0, le=1e4, description="limb damping [N m s/rad]")
    K_h_N_m_per_rad: float = Field(default=54.7, ge=1e-3, le=1e5, description="limb stiffness [N m/rad]")
    K_s_N_m_per_rad: float = Field(default=1905.0, ge=1e-3, le=1e7, description="SEA stiffness at the knee [N m/rad]")
    B_s_N_m_s_per_rad: float = Field(default=9.47, ge=0, le=1e5, description="SEA damping at the knee [N m s/rad]")
    w_f_rad_s: float = Field(default=10.0, gt=0, le=100.0, description="top of the design range [rad/s]")
    delta: float = Field(default=0.3, ge=0, lt=0.5, description="comfort bound on the relative phase lag")
    n_points: int = Field(default=400, ge=20, le=MAX_GRID_POINTS, description="frequencies of the Bode grid")
    device_id: str | None = Field(
        default=None, min_length=1, max_length=64,
        description="design for this knee exoskeleton's own knee model (instead of the I_h ... B_s given)",
    )


class _JobError(Exception):
    """An HTTP error raised in a compute worker (``args``: status, message; picklable)."""


def bode_curves(params, w_rad_s: np.ndarray, alpha, beta) -> tuple[np.ndarray, np.ndarray]:
    """``|Y(jw)|`` [rad/(N m)] and its phase [rad] for gains ``alpha``, ``beta`` (scalars or per-frequency).

    Examples
    --------
    >>> from backend.assist.admittance import TABLE2_PARAMS
    >>> mag, ph = bode_curves(TABLE2_PARAMS, np.array([0.0]), 1.0, 0.0)
    >>> round(float(mag[0]) * 54.7, 6), float(ph[0])
    (1.0, 0.0)
    """
    from backend.assist.admittance import admittance

    y = admittance(params, w_rad_s, alpha, beta)
    # The phase of 1/(K - M w^2 + j B w) runs from 0 to -pi: unwrap so it never jumps.
    return np.abs(y), np.unwrap(np.angle(y))


def _grid(w_f: float, n: int, edges) -> np.ndarray:
    # Log-spaced (a Bode plot) over two decades up to w_f, with the band edges in
    # it so the bands' borders are drawn where they are.
    w = np.geomspace(w_f / 100.0, w_f, n)
    inner = [e for e in edges if 0 < e < w_f]
    return np.unique(np.concatenate([w, np.asarray(inner, dtype=float)]))


def _floats(a) -> list[float]:
    return [float(v) for v in np.asarray(a, dtype=float)]


def design_job(req: DesignRequest) -> str:
    """The design and its curves as JSON text (runs in a compute worker).

    Raises
    ------
    _JobError
        422 with the design's message for infeasible or invalid input.
    """
    from backend.assist.admittance import InvalidParameters, OneDofParams, pointwise_assistance
    from backend.assist.design import InfeasibleBand, design
    from backend.assist.feasible_set import feasible_regions

    try:
        params = OneDofParams(req.I_h_kg_m2, req.B_h_N_m_s_per_rad, req.K_h_N_m_per_rad, req.K_s_N_m_per_rad, req.B_s_N_m_s_per_rad)
        result = design(params, req.w_f_rad_s, req.delta)
    except (InfeasibleBand, InvalidParameters) as exc:
        raise _JobError(422, str(exc)) from None
    except ValueError as exc:
        raise _JobError(422, str(exc)) from None
    out = result.as_dict()
    w = _grid(req.w_f_rad_s, req.n_points, result.schedule.edges_rad_s)
    a_sched, b_sched = result.schedule.evaluate(w)
    ofac = (result.ofac.alpha, result.ofac.beta)
    mag_u, ph_u = bode_curves(params, w, 1.0, 0.0)
    mag_o, ph_o = bode_curves(params, w, *ofac)
    mag_f, ph_f = bode_curves(params, w, a_sched, b_sched)
    out["bode"] = {
        "w_rad_s": _floats(w),
        "magnitude_rad_per_N_m": {"unassisted": _floats(mag_u), "ofac": _floats(mag_o), "fuzzy_ofac": _floats(mag_f)},
        "phase_rad": {"unassisted": _floats(ph_u), "ofac": _floats(ph_o), "fuzzy_ofac": _floats(ph_f)},
        "pointwise_assistance": {
            "ofac": _floats(pointwise_assistance(params, w, *ofac)),
            "fuzzy_ofac": _floats(pointwise_assistance(params, w, a_sched, b_sched)),
        },
        "alpha": _floats(a_sched),
        "beta_s": _floats(b_sched),
    }
    out["natural_frequency_rad_s"] = params.natural_frequency_rad_s
    try:
        out["feasible_sets"] = [r.as_dict() for r in feasible_regions(result)]
    except ValueError as exc:  # a band whose set has no interior (delta = 0): the design stands, no drawing
        out["feasible_sets"] = None
        out["notes"] = [str(exc)]
    try:
        return json.dumps(out, allow_nan=False)
    except ValueError:  # an extreme but valid input can overflow the design's numbers
        raise _JobError(422, "the design is not finite for these parameters; check the limb and SEA values") from None


async def _run(request: Request, job, *args) -> Any:
    pool = getattr(request.app.state, "compute", None)
    if pool is None:  # an app without the lifespan's pool (e.g. a test app)
        pool = request.app.state.compute = ComputePool()
    try:
        return await pool.run(job, *args)
    except _JobError as exc:
        raise HTTPException(exc.args[0], exc.args[1]) from None
    except ComputeUnavailable as exc:
        raise HTTPException(503, str(exc)) from None


_MODEL_FIELDS = ("I_h_kg_m2", "B_h_N_m_s_per_rad", "K_h_N_m_per_rad", "K_s_N_m_per_rad", "B_s_N_m_s_per_rad")


def _for_device(req: DesignRequest, request: Request) -> DesignRequest:
    """The request with the device's knee model in place of the limb and SEA values."""
    from backend.session.knee_law import knee_params_from_info

    given = set(req.model_fields_set) & set(_MODEL_FIELDS)
    if given:
        raise HTTPException(422, f"give device_id or the knee model ({', '.join(sorted(given))}), not both")
    registry = getattr(request.app.state, "devices", None)
    record = registry.get(req.device_id) if registry is not None else None
    if record is None:
        raise HTTPException(404, f"unknown device {req.device_id!r}")
    if record.kind != "knee_exo":
        raise HTTPException(422, f"device {req.device_id!r} is a {record.kind!r} device, not a knee exoskeleton")
    p = knee_params_from_info(record.info or {})
    return req.model_copy(update={
        "I_h_kg_m2": p.M_h_kg_m2, "B_h_N_m_s_per_rad": p.B_h_N_m_s_per_rad, "K_h_N_m_per_rad": p.K_h_N_m_per_rad,
        "K_s_N_m_per_rad": p.K_s_N_m_per_rad, "B_s_N_m_s_per_rad": p.B_s_N_m_s_per_rad, "device_id": None,
    })


@router.post("/design", responses={404: {}, 422: {}})
async def design_route(req: DesignRequest, request: Request) -> Response:
    """Fuzzy OFAC design for one patient, with Bode curves, point-wise assistance and the feasible sets.

    The body is the design of ``rehab assist design --json`` (bands, ``ofac``,
    ``schedule``, ``assistance_ratio``, ``worst_pointwise_assistance``,
    ``worst_phase_ratio``, ``membership``, ``stability_bounds``, ``params`` ...) plus
    ``bode``: ``w_rad_s``, ``magnitude_rad_per_N_m`` and ``phase_rad`` for
    ``unassisted``, ``ofac``, ``fuzzy_ofac``, ``pointwise_assistance`` for
    the two assisted ones, and the schedule's ``alpha`` and ``beta_s`` at
    each frequency; and ``feasible_sets``: per band its ``boundary``
    (``alpha``, ``beta``: a closed polygon of eq. 36's feasible set on the
    band's ``constraint_range_rad_s``), the ``designed`` rule, the
    ``unassisted`` point and the ``schedule_path`` across the range.
    With ``device_id`` (a knee exoskeleton), the model is that device's knee.
    """
    if req.device_id is not None:
        req = _for_device(req, request)
    return Response(await _run(request, design_job, req), media_type="application/json")


def feasible_set_job(params: dict, w_f_rad_s: float, delta: float, assist_scale: float) -> str:
    """:func:`backend.assist.live.current_assist` as JSON text (runs in a compute worker)."""
    from backend.assist.admittance import InvalidParameters, OneDofParams
    from backend.assist.design import InfeasibleBand
    from backend.assist.live import current_assist

    try:
        out = current_assist(OneDofParams(**params), w_f_rad_s, delta=delta, assist_scale=assist_scale)
    except (InfeasibleBand, InvalidParameters, ValueError, TypeError) as exc:
        raise _JobError(422, str(exc)) from None
    return json.dumps(out, allow_nan=False)


@session_router.get("/{session_id}/assist", responses={404: {}, 422: {}})
async def session_assist(
    session_id: str,
    request: Request,
    feasible_set: bool = Query(False, description="add the feasible sets at the current delta and assistance scale"),
    db: DbSession = Depends(get_db),
    user: User = Depends(anyone),
) -> Response:
    """A knee session's settings and the design checked at its start (``design`` is null for passive mode).

    With ``feasible_set=true`` (an active-assisted session), also
    ``feasible_set``: the design at the session's current ``delta`` with
    ``assist_scale``, ``max_assist_scale`` (the most that passes eq. 36 at this
    ``delta``), ``w_f_rad_s``, ``bands``, ``ofac``, ``assistance_ratio`` and
    ``feasible_sets`` (as in ``POST /api/assist/design``, each with
    ``current``: the rule's gains at the current scale); it is computed in the
    compute pool, about 0.2 s.
    """
    try:
        row = visible_session_record(db, user=user, session_id=session_id)
    except PatientNotFound as exc:
        raise HTTPException(404, f"unknown session {session_id!r}") from exc
    stored = row.gains or {}
    if row.device_kind != "knee_exo" or "assist" not in stored:
        raise HTTPException(404, f"session {session_id} is not a knee-exoskeleton session")
    out = {"mode": row.mode, "assist": stored["assist"], "design": stored.get("design")}
    if feasible_set:
        design = stored.get("design") or {}
        if row.mode != "active-assisted" or "params" not in design:
            # Passive and resistive sessions have no schedule; older rows kept no design model.
            out["feasible_set"] = None
        else:
            assist = stored["assist"]
            args = (design["params"], float(assist["w_f_rad_s"]), float(assist["delta"]), float(assist.get("assist_scale", 1.0)))
            out["feasible_set"] = json.loads(await _run(request, feasible_set_job, *args))
    return Response(json.dumps(out, allow_nan=False), media_type="application/json")

"""Review of a knee-exoskeleton session's EMG (seed 000, Table 3): summary, series, comparison.

``GET /api/sessions/{id}/emg/summary``
    Per channel the peak and mean of the linear envelope, the RMS of the
    filtered signal and its extremes (volts), over the session.
``GET /api/sessions/{id}/emg/series?t0=&t1=&max_points=``
    Raw EMG as min/max per bucket (spikes survive decimation) and the mean
    envelope per bucket, on the recording's time axis (seconds since the first
    state frame).
``GET /api/emg/compare?assisted=ID&unassisted=ID``
    Table 3's comparison of two sessions of one patient: per channel the
    unassisted and assisted figures and the reduction in percent.

%MVC. When the patient has a reference contraction recorded before the
session started (:func:`backend.emg.reference_service.reference_for_session`),
every answer says ``"normalisation": "mvc"`` and carries the ``reference``
(id, date, ``mvc_V`` and ``mvc_rms_V`` per muscle); the summary's channels
gain ``rms_pct_mvc``, ``peak_envelope_pct_mvc`` and ``mean_envelope_pct_mvc``
(:func:`backend.emg.mvc.percent_fields`), the series' channels
``envelope_pct_mvc`` (the envelope over ``mvc_V``), and the comparison's rows
``unassisted_*_pct_mvc`` / ``assisted_*_pct_mvc``, each session over its own
reference, with the reductions then taken of the %MVC figures
(``reduction_basis: "pct_mvc"``: with one reference for both they equal the
volts' reductions; with two, only they compare like with like). Without a
reference: ``"normalisation": "none"``, volts only, ``reference`` null; a
comparison with a reference for one session only stays in volts and says so
in ``notice``.

Access is the review's (:func:`backend.session.service.visible_session_record`:
anyone who may see the patient); the summary and the comparison are audited
as ``session.review`` (one entry per session), the series calls a chart makes
while zooming are not, as for the recording's series.

Reading a recording and filtering it takes up to seconds for a long session:
it runs in the compute pool (:mod:`backend.compute`), never in the web
process, which relays the live streams. The pipeline is
:func:`backend.emg.pipeline.process` with zero-phase filters (offline: no
lag), per contiguous stretch of the recording; a stretch after a gap in the
block sequence starts its filters afresh, and the first ``SETTLE_S`` of
every stretch (filter start-up) is left out of the summary. The figures are
in volts; %MVC (above) is computed from them and the patient's reference.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Request
from sqlalchemy.orm import Session as DbSession

from backend.audit.service import record
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.compute import ComputePool, ComputeUnavailable
from backend.patient.service import PatientNotFound
from backend.session.models import SessionRecord
from backend.session.service import visible_session_record
from backend.user.models import ROLES, User

__all__ = ["router", "compare_router", "load_emg", "summary_job", "series_job", "compare_job", "SETTLE_S"]

router = APIRouter(prefix="/api/sessions", tags=["emg"])
compare_router = APIRouter(prefix="/api/emg", tags=["emg"])
anyone = require_role(*ROLES)

#: Filter start-up left out of each contiguous stretch's summary [s].
SETTLE_S = 0.5
#: Stretches shorter than this are shown raw but not filtered [s].
MIN_STRETCH_S = 1.0
MAX_POINTS = 20_000
_SEQ_MOD = 1 << 32


class _JobError(Exception):
    """An HTTP error raised in a compute worker (``args``: status, message; picklable)."""


# -- in the compute worker ------------------------------------------------------------
@lru_cache(maxsize=2)
def _load_cached(path: str, _mtime_ns: int, _size: int) -> dict:
    return load_emg(path)


def load_emg(path: str) -> dict:
    """A recording's EMG, split into contiguous stretches and filtered.

    Returns
    -------
    dict
        ``channels``, ``fs_hz``, ``gaps`` (breaks in the block sequence),
        ``stretches``: a list of ``{"t_s", "raw", "processed"}`` (``processed``
        is an :class:`~backend.emg.pipeline.EmgProcessed` or None for a
        stretch too short to filter), ``duration_s`` (of the state frames).

    Raises
    ------
    _JobError
        404 without EMG frames, 409 for an unreadable recording.
    """
    from backend.emg.pipeline import EmgPipelineConfig, process
    from backend.emg.summary import CHANNEL_NAMES
    from backend.recording.reader import RecordingError, open_recording

    try:
        recording = open_recording(path)
        summary = recording.summary()
    except RecordingError as exc:
        raise _JobError(409, f"the recording cannot be read: {exc}") from None
    start_ns = summary.get("start_ns")
    blocks: list[tuple[int, int, float, np.ndarray]] = []
    for frame, _raw in recording.frames("emg"):
        x = np.asarray(frame.samples, dtype=float)
        if x.ndim == 2 and x.shape[1] > 0 and np.all(np.isfinite(x)):
            blocks.append((frame.seq, frame.t_ns, float(frame.sample_rate_hz), x))
    if not blocks or start_ns is None:
        raise _JobError(404, "this session has no EMG in its recording")
    fs = blocks[0][2]
    n_ch = blocks[0][3].shape[0]
    # Contiguous stretches: consecutive block numbers at one rate and channel count.
    runs: list[list[tuple[int, int, float, np.ndarray]]] = [[blocks[0]]]
    for b in blocks[1:]:
        prev = runs[-1][-1]
        if (b[0] - prev[0]) % _SEQ_MOD == 1 and b[2] == fs and b[3].shape[0] == n_ch:
            runs[-1].append(b)
        elif b[2] == fs and b[3].shape[0] == n_ch:
            runs.append([b])
    config = EmgPipelineConfig(fs_hz=fs)
    stretches = []
    for run in runs:
        raw = np.concatenate([b[3] for b in run], axis=1)
        # A frame is stamped when it is sent, at the end of its block: the
        # stretch's first sample is (n - 1) samples before the first stamp.
        t0 = (run[0][1] - start_ns) * 1e-9 - (run[0][3].shape[1] - 1) / fs
        t = t0 + np.arange(raw.shape[1]) / fs
        processed = process(raw, config, zero_phase=True) if raw.shape[1] >= MIN_STRETCH_S * fs else None
        stretches.append({"t_s": t, "raw": raw, "processed": processed})
    names = CHANNEL_NAMES if n_ch == len(CHANNEL_NAMES) else tuple(f"ch{i + 1}" for i in range(n_ch))
    return {
        "channels": names,
        "fs_hz": fs,
        "gaps": len(runs) - 1,
        "stretches": stretches,
        "duration_s": float(summary.get("duration_s") or 0.0),
    }


def _emg(path: str) -> dict:
    p = Path(path)
    if not p.is_file():
        raise _JobError(404, "this session has no recording")
    st = p.stat()
    return _load_cached(str(p), st.st_mtime_ns, st.st_size)


def _session_summary(data: dict):
    """:class:`~backend.emg.summary.SessionSummary` over the session (state frames' span), stretches joined."""
    from backend.emg.pipeline import EmgProcessed
    from backend.emg.summary import session_summary

    fs = data["fs_hz"]
    end = data["duration_s"]
    parts = []
    for s in data["stretches"]:
        out = s["processed"]
        if out is None:
            continue
        keep = (s["t_s"] >= 0.0) & (s["t_s"] <= end)
        keep[: int(SETTLE_S * fs)] = False
        if keep.any():
            parts.append((out.filtered[:, keep], out.envelope[:, keep], out.rms[:, keep]))
    if not parts:
        raise _JobError(409, f"the session's EMG is too short to summarise (needs more than {MIN_STRETCH_S + SETTLE_S:g} s)")
    joined = EmgProcessed(
        np.concatenate([p[0] for p in parts], axis=1),
        np.concatenate([p[1] for p in parts], axis=1),
        np.concatenate([p[2] for p in parts], axis=1),
        None,
        fs,
    )
    return session_summary(joined, names=data["channels"], skip_s=0.0)


def _normalised_channels(channels: list[dict], reference: dict | None) -> list[dict]:
    """The summary's channel dicts with their %MVC figures (unchanged without a reference)."""
    from backend.emg.mvc import percent_fields

    if reference is None:
        return channels
    return [{**c, **percent_fields(c["name"], rms_V=c["rms"], peak_envelope_V=c["peak_envelope"],
                                   mean_envelope_V=c["mean_envelope"], reference=reference)} for c in channels]


def _normalisation(reference: dict | None) -> dict:
    return {"normalisation": "mvc" if reference is not None else "none", "reference": reference}


def summary_job(path: str, reference: dict | None = None) -> dict:
    """``GET .../emg/summary`` in a compute worker (``reference``: the patient's MVC levels, for %MVC)."""
    data = _emg(path)
    s = _session_summary(data).as_dict()
    s["channels"] = _normalised_channels(s["channels"], reference)
    return {**s, "unit": "V", "fs_hz": data["fs_hz"], "gaps": data["gaps"], "settle_s": SETTLE_S, **_normalisation(reference)}


def series_job(path: str, t0: float | None, t1: float | None, max_points: int, reference: dict | None = None) -> dict:
    """``GET .../emg/series`` in a compute worker (``reference``: the patient's MVC levels, for %MVC)."""
    data = _emg(path)
    names = data["channels"]
    n_ch = len(names)
    ts, raws, envs = [], [], []
    for s in data["stretches"]:
        ts.append(s["t_s"])
        raws.append(s["raw"])
        envs.append(s["processed"].envelope if s["processed"] is not None else np.full_like(s["raw"], np.nan))
        # A NaN sample between stretches: the chart shows the gap instead of a line across it.
        ts.append(np.array([s["t_s"][-1] + 0.5 / data["fs_hz"]]))
        raws.append(np.full((n_ch, 1), np.nan))
        envs.append(np.full((n_ch, 1), np.nan))
    t = np.concatenate(ts)
    raw = np.concatenate(raws, axis=1)
    env = np.concatenate(envs, axis=1)
    lo = 0.0 if t0 is None else t0
    hi = data["duration_s"] if t1 is None else t1
    if hi <= lo:
        raise _JobError(422, f"t1 must be after t0, got [{lo:g}, {hi:g}] s")
    sel = (t >= lo) & (t <= hi)
    t, raw, env = t[sel], raw[:, sel], env[:, sel]
    n = t.size
    decimated = n > max_points
    if decimated:
        edges = np.linspace(0, n, max_points + 1).astype(int)[:-1]
        counts = np.diff(np.append(edges, n))
        with np.errstate(invalid="ignore"):
            tb = np.add.reduceat(t, edges) / counts
            rmin = np.minimum.reduceat(raw, edges, axis=1)
            rmax = np.maximum.reduceat(raw, edges, axis=1)
            eb = np.add.reduceat(env, edges, axis=1) / counts
    else:
        tb, rmin, rmax, eb = t, raw, raw, env
    channels = {
        name: {"raw_min": _json_floats(rmin[i]), "raw_max": _json_floats(rmax[i]), "envelope": _json_floats(eb[i])}
        for i, name in enumerate(names)
    }
    if reference is not None:
        for i, name in enumerate(names):
            mvc = (reference.get("mvc_V") or {}).get(name)
            channels[name]["mvc_V"] = mvc
            channels[name]["envelope_pct_mvc"] = _json_floats(100.0 * eb[i] / mvc) if mvc else None
    return {
        "t_s": _json_floats(tb),
        "n_samples": int(n),
        "decimated": bool(decimated),
        "unit": "V",
        "gaps": data["gaps"],
        "channels": channels,
        **_normalisation(reference),
    }


def compare_job(assisted_path: str, unassisted_path: str, assisted_reference: dict | None = None,
                unassisted_reference: dict | None = None) -> dict:
    """``GET /api/emg/compare`` in a compute worker (each session with its own reference, if any)."""
    from backend.emg.mvc import percent_fields
    from backend.emg.pipeline import EmgInputError
    from backend.emg.summary import ChannelComparison, compare_sessions

    a = _session_summary(_emg(assisted_path))
    u = _session_summary(_emg(unassisted_path))
    try:
        rows = compare_sessions(u, a)
    except EmgInputError as exc:
        raise _JobError(422, str(exc)) from None
    out_rows = [r.as_row() for r in rows]
    normalised = assisted_reference is not None and unassisted_reference is not None
    notice = None
    if normalised:
        for row, r in zip(out_rows, rows):
            for role, summary, reference in (("unassisted", r.unassisted, unassisted_reference),
                                             ("assisted", r.assisted, assisted_reference)):
                pct = percent_fields(r.name, rms_V=summary.rms, peak_envelope_V=summary.peak_envelope,
                                     mean_envelope_V=summary.mean_envelope, reference=reference)
                row.update({f"{role}_{k}": v for k, v in pct.items()})
            for q in ("rms", "peak_envelope", "mean_envelope"):
                u_pct, a_pct = row[f"unassisted_{q}_pct_mvc"], row[f"assisted_{q}_pct_mvc"]
                if u_pct is not None and a_pct is not None:
                    row[f"{q}_reduction_pct"] = ChannelComparison._reduction(u_pct, a_pct)
    elif assisted_reference is not None or unassisted_reference is not None:
        which = "assisted" if assisted_reference is not None else "unassisted"
        notice = f"only the {which} session has a reference contraction before it: both are compared in volts"
    return {
        "unit": "V",
        "channels": out_rows,
        "duration_s": {"assisted": a.duration_s, "unassisted": u.duration_s},
        "normalisation": "mvc" if normalised else "none",
        "reduction_basis": "pct_mvc" if normalised else "V",
        "references": {"assisted": assisted_reference, "unassisted": unassisted_reference},
        "notice": notice,
    }


def _json_floats(values) -> list[float | None]:
    return [None if not math.isfinite(v) else v for v in np.asarray(values, dtype=float).tolist()]


# -- in the web process ----------------------------------------------------------------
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


def _knee_row(db: DbSession, user: User, session_id: str) -> SessionRecord:
    try:
        row = visible_session_record(db, user=user, session_id=session_id)
    except PatientNotFound as exc:
        raise HTTPException(404, f"unknown session {session_id!r}") from exc
    if row.device_kind != "knee_exo":
        raise HTTPException(404, f"session {session_id} ran on a {row.device_kind} device: it has no EMG")
    if not row.recording_path:
        raise HTTPException(404, "this session has no recording")
    return row


def _reference(db: DbSession, row: SessionRecord) -> dict | None:
    """The patient's reference contraction for this session, or None."""
    from backend.emg.reference_service import reference_for_session

    return reference_for_session(db, patient_id=row.patient_id, started_at=row.started_at, session_id=row.id)


@router.get("/{session_id}/emg/summary", responses={404: {}, 409: {}})
async def emg_summary(session_id: str, request: Request, db: DbSession = Depends(get_db), user: User = Depends(anyone)) -> dict:
    """Peak and mean envelope, RMS and extremes per EMG channel [V] of a knee session (and %MVC with a reference)."""
    row = _knee_row(db, user, session_id)
    out = await _run(request, summary_job, row.recording_path, _reference(db, row))
    record(db, action="session.review", actor=user, target_type="session", target_id=session_id, patient_id=row.patient_id, ip=client_ip(request))
    return out


@router.get("/{session_id}/emg/series", responses={404: {}, 409: {}})
async def emg_series(
    session_id: str,
    request: Request,
    t0: float | None = Query(default=None, ge=0, le=1e7, allow_inf_nan=False),
    t1: float | None = Query(default=None, ge=0, le=1e7, allow_inf_nan=False),
    max_points: int = Query(default=2000, ge=10, le=MAX_POINTS),
    db: DbSession = Depends(get_db),
    user: User = Depends(anyone),
) -> dict:
    """Raw EMG (min/max per bucket) and envelope (mean per bucket, and in %MVC with a reference) per channel over ``[t0, t1]`` s."""
    row = _knee_row(db, user, session_id)
    return await _run(request, series_job, row.recording_path, t0, t1, max_points, _reference(db, row))


@compare_router.get("/compare", responses={404: {}, 409: {}, 422: {}})
async def emg_compare(
    request: Request,
    assisted: str = Query(min_length=1, max_length=64, description="session id with assistance"),
    unassisted: str = Query(min_length=1, max_length=64, description="session id without (or with less) assistance"),
    db: DbSession = Depends(get_db),
    user: User = Depends(anyone),
) -> dict:
    """Table 3 of seed 000 for two knee sessions of one patient: figures and reductions per channel."""
    if assisted == unassisted:
        raise HTTPException(422, "choose two different sessions to compare")
    a = _knee_row(db, user, assisted)
    u = _knee_row(db, user, unassisted)
    if a.patient_id != u.patient_id:
        raise HTTPException(422, "the two sessions are of different patients")
    out = await _run(request, compare_job, a.recording_path, u.recording_path, _reference(db, a), _reference(db, u))
    for row in (a, u):
        record(db, action="session.review", actor=user, target_type="session", target_id=row.id, patient_id=row.patient_id, ip=client_ip(request))
    out["assisted"] = {"id": a.id, "mode": a.mode, "started_at": a.started_at.isoformat()}
    out["unassisted"] = {"id": u.id, "mode": u.mode, "started_at": u.started_at.isoformat()}
    return out

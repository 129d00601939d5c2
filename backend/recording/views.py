"""Review of recorded sessions: decimated series, events, summary, exports.

Reading a review summary and exporting are audited (``session.review``,
``session.export.csv``, ``session.export.mcap``); the series calls a chart
makes while zooming are not, so the log counts what a person opened, not
each redraw.
"""

from __future__ import annotations

import io
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import FileResponse, StreamingResponse
from sqlalchemy.orm import Session as DbSession
from starlette.concurrency import run_in_threadpool

from backend.audit.service import record
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.patient.service import PatientNotFound
from backend.recording.reader import Recording, RecordingError, open_recording, to_csv
from backend.session.models import SessionRecord
from backend.session.service import visible_session_record
from backend.user.models import ROLES, User

router = APIRouter(prefix="/api/sessions", tags=["recordings"])
anyone = require_role(*ROLES)

MAX_POINTS = 20_000


def _row(db: DbSession, user: User, session_id: str) -> SessionRecord:
    try:
        return visible_session_record(db, user=user, session_id=session_id)
    except PatientNotFound as exc:
        raise HTTPException(404, f"unknown session {session_id!r}") from exc


@lru_cache(maxsize=4)
def _open(path: str, _mtime_ns: int, _size: int) -> Recording:
    # Keyed on the file's state: a chart zooming through a finished session reuses
    # the loaded tables (reading a long session takes seconds); a growing file is reread.
    recording = open_recording(path)
    recording.summary()  # load the tables now, once
    return recording


def _recording(row: SessionRecord) -> Recording:
    path = Path(row.recording_path) if row.recording_path else None
    if path is None or not path.is_file():
        raise HTTPException(404, "this session has no recording")
    stat = path.stat()
    try:
        return _open(str(path), stat.st_mtime_ns, stat.st_size)
    except RecordingError as exc:
        raise HTTPException(409, f"the recording cannot be read: {exc}") from exc


def _json_floats(values) -> list[float | None]:
    # JSON has no NaN: a gap in a channel is null.
    return [None if not math.isfinite(v) else v for v in np.asarray(values, dtype=float).tolist()]


@router.get("/{session_id}/recording/series", responses={404: {}, 409: {}})
def series_route(
    session_id: str,
    channels: str = Query(default="x_m,x_c_m,force_N", max_length=500, description="comma-separated channel names"),
    t0: float | None = Query(default=None, ge=0, le=1e7, allow_inf_nan=False),
    t1: float | None = Query(default=None, ge=0, le=1e7, allow_inf_nan=False),
    max_points: int = Query(default=2000, ge=1, le=MAX_POINTS),
    db: DbSession = Depends(get_db),
    user: User = Depends(anyone),
) -> dict:
    """Min/max/mean per bucket of each channel over ``[t0, t1]`` s since the start."""
    names = [c.strip() for c in channels.split(",") if c.strip()]
    recording = _recording(_row(db, user, session_id))
    try:
        data = recording.series(names, t0_s=t0, t1_s=t1, max_points=max_points)
    except KeyError as exc:
        raise HTTPException(422, f"unknown channel {exc.args[0]!r}; recorded: {', '.join(recording.units)}") from exc
    return {
        "t_s": _json_floats(data["t_s"]),
        "n_samples": data["n_samples"],
        "decimated": data["decimated"],
        "channels": {
            name: {"unit": c["unit"], "min": _json_floats(c["min"]), "max": _json_floats(c["max"]), "mean": _json_floats(c["mean"])}
            for name, c in data["channels"].items()
        },
    }


@router.get("/{session_id}/recording/events", responses={404: {}, 409: {}})
def events_route(session_id: str, db: DbSession = Depends(get_db), user: User = Depends(anyone)) -> list[dict]:
    """Events on the time axis: ``t_s`` since the first state frame."""
    recording = _recording(_row(db, user, session_id))
    start_ns = recording.summary()["start_ns"] or 0
    events = []
    for e in recording.events():
        detail = {k: v for k, v in e.items() if k not in ("kind", "t_ns")}
        events.append({"t_s": (e["t_ns"] - start_ns) * 1e-9, "kind": e["kind"], "detail": detail})
    return events


@router.get("/{session_id}/recording/summary", responses={404: {}, 409: {}})
def summary_route(session_id: str, request: Request, db: DbSession = Depends(get_db), user: User = Depends(anyone)) -> dict:
    row = _row(db, user, session_id)
    summary = _recording(row).summary()
    record(db, action="session.review", actor=user, target_type="session", target_id=session_id, patient_id=row.patient_id, ip=client_ip(request))
    return summary


@router.get("/{session_id}/export.csv", responses={404: {}, 409: {}})
async def csv_route(session_id: str, request: Request, db: DbSession = Depends(get_db), user: User = Depends(anyone)):
    row = _row(db, user, session_id)
    recording = _recording(row)
    text = io.StringIO(newline="")
    await run_in_threadpool(to_csv, recording, text)
    record(db, action="session.export.csv", actor=user, target_type="session", target_id=session_id, patient_id=row.patient_id, ip=client_ip(request))
    headers = {"Content-Disposition": f'attachment; filename="session-{session_id}.csv"'}
    return StreamingResponse(iter([text.getvalue()]), media_type="text/csv", headers=headers)


@router.get("/{session_id}/recording.mcap", responses={404: {}})
def mcap_route(session_id: str, request: Request, db: DbSession = Depends(get_db), user: User = Depends(anyone)):
    row = _row(db, user, session_id)
    path = Path(row.recording_path) if row.recording_path else None
    if path is None or not path.is_file():
        raise HTTPException(404, "this session has no recording")
    record(db, action="session.export.mcap", actor=user, target_type="session", target_id=session_id, patient_id=row.patient_id, ip=client_ip(request))
    return FileResponse(path, media_type="application/octet-stream", filename=f"session-{session_id}.mcap")



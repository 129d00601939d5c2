"""Routes of a patient's cable-robot calibrations.

``POST /api/patients/{patient_id}/cable-calibrations``  ``{"device_id"}``: start the
manoeuvre on the device (a session of mode ``calibration``) → 202 with the
``running`` row and its progress; 404 unknown patient (or not the user's to
treat) or device, 409 device busy, offline, e-stopped, not a cable robot or
not confirming the relaxed patient, 422 bad input or limits.
``GET  /api/patients/{patient_id}/cable-calibrations``  the history, newest first.
``GET  /api/patients/{patient_id}/cable-calibrations/{calibration_id}``  one, with
the fit, its held-out error and the plot series (and ``progress`` while it runs).

Therapists assigned to the patient (and admins) calibrate; whoever may see the
patient may read. Every call is audited (one ``patient.calibration.create`` per run).
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Request
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.audit.service import record
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.calibration.models import CableCalibration
from backend.calibration.service import (
    DURATION_S,
    CalibrationRunError,
    ask_to_relax,
    history,
    mark_stale,
    progress_of,
    start,
    supervise,
)
from backend.compute import ComputePool
from backend.ids import PathId
from backend.patient.service import PatientNotFound, visible_patient
from backend.resist.calibration import CALIBRATION_MOTION
from backend.session.service import SessionError
from backend.timeutil import as_utc
from backend.user.models import ROLES, User

__all__ = ["router", "CalibrationCreate", "CalibrationRead"]

router = APIRouter(tags=["calibration"])
anyone = require_role(*ROLES)
carers = require_role("admin", "therapist")


class CalibrationCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    device_id: str = Field(min_length=1, max_length=64, description="a cable robot")


class CalibrationRead(BaseModel):
    id: int
    patient_id: int
    created_by: int
    created_at: datetime
    finished_at: datetime | None
    device_id: str
    session_id: str | None
    status: str = Field(description="running, done or failed")
    error: str | None
    held_out_rms_Nm: dict[str, float] | None = Field(default=None, description="hip, knee: the fit's RMS error on held-out motion")
    relax: dict[str, Any] | None = Field(default=None, description="how the patient was asked to relax")
    result: dict[str, Any] | None = Field(default=None, description="summary (and, for one calibration, the plot series)")
    fit: dict[str, Any] | None = Field(default=None, description="the tau_m model sessions load (one calibration only)")
    progress: dict[str, Any] | None = Field(default=None, description="while running: stage, t_s, fraction, duration_s, session_id")


def _read(row: CableCalibration, *, detail: bool, progress: dict | None = None) -> CalibrationRead:
    result = row.result
    if result is not None and not detail:
        result = {k: v for k, v in result.items() if k != "series"}
    return CalibrationRead(
        id=row.id,
        patient_id=row.patient_id,
        created_by=row.created_by,
        created_at=as_utc(row.created_at),
        finished_at=as_utc(row.finished_at) if row.finished_at else None,
        device_id=row.device_id,
        session_id=row.session_id,
        status=row.status,
        error=row.error,
        held_out_rms_Nm=(row.result or {}).get("held_out_rms_Nm"),
        relax=row.relax,
        result=result,
        fit=row.fit if detail else None,
        progress=progress if row.status == "running" else None,
    )


def _patient(db: Session, user: User, patient_id: int, *, treat: bool = False):
    try:
        return visible_patient(db, user=user, patient_id=patient_id, treat=treat)
    except PatientNotFound as exc:
        raise HTTPException(404, "unknown patient") from exc


@router.post("/api/patients/{patient_id}/cable-calibrations", status_code=202, response_model=CalibrationRead,
             responses={404: {}, 409: {}})
async def create_route(patient_id: PathId, spec: CalibrationCreate, request: Request, db: Session = Depends(get_db),
                       user: User = Depends(carers)):
    """Run the calibration manoeuvre on a cable robot (20 s, patient relaxed), then fit tau_m."""
    patient = await asyncio.to_thread(_patient, db, user, patient_id, treat=True)
    app = request.app
    relax: dict = {}

    def before_motion(info: dict) -> dict:
        relax.update(ask_to_relax(app.state.zenoh, site=app.state.devices.site, device_id=spec.device_id, info=info))
        return relax

    def launch():
        try:
            return app.state.sessions.create_calibration(
                patient_id=patient.id, device_id=spec.device_id, therapist_id=user.id, patient_limits=dict(patient.limits),
                motion=CALIBRATION_MOTION, duration_s=DURATION_S, before_motion=before_motion)
        except SessionError as exc:
            raise HTTPException(exc.status, exc.message) from exc
        except CalibrationRunError as exc:
            raise HTTPException(409, str(exc)) from exc

    session = await run_in_threadpool(launch)

    def begin() -> CableCalibration:
        row = start(db, patient=patient, user_id=user.id, device_id=spec.device_id, session_id=session.id, relax=relax or None)
        record(db, action="patient.calibration.create", actor=user, target_type="cable_calibration", target_id=row.id,
               patient_id=patient.id, ip=client_ip(request))
        return row

    try:
        row = await asyncio.to_thread(begin)
    except BaseException:
        # No row, so no supervision: the robot must not hold the leg with nobody to stop it.
        session.runner.request_stop("calibration: it could not be recorded")
        raise
    progress = progress_of(app)
    progress.start(row.id, session_id=session.id, duration_s=DURATION_S)
    pool: ComputePool | None = getattr(app.state, "compute", None)
    if pool is None:
        pool = app.state.compute = ComputePool()
    task = asyncio.create_task(supervise(calibration_id=row.id, session=session, pool=pool, db_factory=app.state.db,
                                         progress=progress))
    tasks = getattr(app.state, "background_tasks", None)
    if tasks is None:
        tasks = app.state.background_tasks = set()
    tasks.add(task)
    task.add_done_callback(tasks.discard)
    return _read(row, detail=False, progress=progress.get(row.id))


@router.get("/api/patients/{patient_id}/cable-calibrations", response_model=list[CalibrationRead], responses={404: {}})
def list_route(patient_id: PathId, request: Request, db: Session = Depends(get_db), user: User = Depends(anyone)):
    """The patient's calibrations, newest first (no plot series)."""
    patient = _patient(db, user, patient_id)
    # Progress before the rows: a run ends by committing its row, then dropping its
    # progress, so a row read after its progress is never "running" without one.
    progress = progress_of(request.app).snapshot()
    mark_stale(db, running_here=set(progress), patient_id=patient.id)
    rows = [_read(row, detail=False, progress=progress.get(row.id)) for row in history(db, patient_id=patient.id)]
    record(db, action="patient.calibration.read", actor=user, target_type="patient", target_id=patient.id,
           patient_id=patient.id, ip=client_ip(request))
    return rows


@router.get("/api/patients/{patient_id}/cable-calibrations/{calibration_id}", response_model=CalibrationRead,
            responses={404: {}})
def read_route(patient_id: PathId, calibration_id: PathId, request: Request, db: Session = Depends(get_db),
               user: User = Depends(anyone)):
    """One calibration with its fit, held-out error and measured-versus-fitted series."""
    patient = _patient(db, user, patient_id)
    progress = progress_of(request.app).snapshot()  # before the row, as in list_route
    row = db.get(CableCalibration, calibration_id)
    if row is None or row.patient_id != patient.id:
        raise HTTPException(404, "unknown calibration")
    if mark_stale(db, running_here=set(progress), patient_id=patient.id):
        db.refresh(row)
    found = _read(row, detail=True, progress=progress.get(row.id))
    record(db, action="patient.calibration.read", actor=user, target_type="cable_calibration", target_id=row.id,
           patient_id=patient.id, ip=client_ip(request))
    return found

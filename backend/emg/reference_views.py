"""Routes of a patient's EMG reference contractions (MVC) on the knee exoskeleton.

``POST /api/patients/{patient_id}/emg-references``  ``{"device_id": "exo-1"}`` (or
``{}``: the first idle online knee exoskeleton): start the trial on the device (a
session of mode ``emg-reference``, :mod:`backend.emg.reference_service`) → 202 with
the ``running`` row and its progress (``stage``: rest, contract, relax, computing);
404 unknown patient (or not the user's to treat) or device, 409 no knee exoskeleton
online, the device offline, busy, e-stopped, not a knee exoskeleton or not
confirming the contraction hint, 422 bad input or limits.
``GET  /api/patients/{patient_id}/emg-references``  the trials, newest first; the
first ``done`` one is the patient's current reference.
``GET  /api/patients/{patient_id}/emg-references/{reference_id}``  one trial.

Therapists assigned to the patient (and admins) record; whoever may see the
patient may read. Every call is audited (one ``patient.emg_reference.create`` per
trial, ``patient.emg_reference.read`` per read).
"""

from __future__ import annotations

import asyncio
import math
from datetime import datetime
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Request
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.audit.service import record
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.compute import ComputePool
from backend.emg.models import EmgReference
from backend.emg.reference_service import (
    HOLD_DEG,
    ReferenceRunError,
    ask_to_contract,
    history,
    mark_stale,
    progress_of,
    start,
    supervise,
)
from backend.ids import PathId
from backend.patient.service import PatientNotFound, visible_patient
from backend.session.service import SessionError
from backend.timeutil import as_utc
from backend.user.models import ROLES, User

__all__ = ["router", "EmgReferenceCreate", "EmgReferenceRead"]

router = APIRouter(tags=["emg"])
anyone = require_role(*ROLES)
carers = require_role("admin", "therapist")


class EmgReferenceCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    device_id: str | None = Field(default=None, min_length=1, max_length=64,
                                  description="a knee exoskeleton; none: the first idle online one")


class EmgReferenceRead(BaseModel):
    id: int
    patient_id: int
    created_by: int
    created_at: datetime
    finished_at: datetime | None
    device_id: str
    session_id: str | None
    status: str = Field(description="running, done or failed")
    error: str | None
    mvc_V: dict[str, float] | None = Field(default=None, description="per muscle: the best 500 ms window's mean envelope [V]")
    mvc_rms_V: dict[str, float] | None = Field(default=None, description="per muscle: the RMS over that window [V]")
    result: dict[str, Any] | None = Field(default=None, description="protocol, hold angle, hint, window times, rest levels, contrasts")
    progress: dict[str, Any] | None = Field(default=None, description="while running: stage, t_s, fraction, duration_s, session_id, protocol")


def _read(row: EmgReference, progress: dict | None = None) -> EmgReferenceRead:
    return EmgReferenceRead(
        id=row.id,
        patient_id=row.patient_id,
        created_by=row.created_by,
        created_at=as_utc(row.created_at),
        finished_at=as_utc(row.finished_at) if row.finished_at else None,
        device_id=row.device_id,
        session_id=row.session_id,
        status=row.status,
        error=row.error,
        mvc_V=row.mvc_V,
        mvc_rms_V=row.mvc_rms_V,
        result=row.result,
        progress=progress if row.status == "running" else None,
    )


def _patient(db: Session, user: User, patient_id: int, *, treat: bool = False):
    try:
        return visible_patient(db, user=user, patient_id=patient_id, treat=treat)
    except PatientNotFound as exc:
        raise HTTPException(404, "unknown patient") from exc


def _knee_device(app, device_id: str | None) -> str:
    """The device asked for, or the first idle online knee exoskeleton (409 when there is none)."""
    if device_id is not None:
        return device_id
    knees = [d for d in app.state.devices.list() if d.online and d.kind == "knee_exo"]
    if not knees:
        raise HTTPException(409, "no knee exoskeleton is online: switch one on (or start its simulator) and try again")
    idle = [d for d in knees if d.busy_session_id is None]
    return (idle or knees)[0].id  # a busy one: the session manager says which session holds it


@router.post("/api/patients/{patient_id}/emg-references", status_code=202, response_model=EmgReferenceRead,
             responses={404: {}, 409: {}, 422: {}})
async def create_route(patient_id: PathId, spec: EmgReferenceCreate, request: Request, db: Session = Depends(get_db),
                       user: User = Depends(carers)):
    """Record a reference contraction on a knee exoskeleton (8 s: rest, 4 s maximal push, rest), then its MVC levels."""
    patient = await asyncio.to_thread(_patient, db, user, patient_id, treat=True)
    app = request.app
    device_id = _knee_device(app, spec.device_id)
    contraction: dict = {}

    def before_motion(info: dict) -> dict:
        contraction.update(ask_to_contract(app.state.zenoh, site=app.state.devices.site, device_id=device_id, info=info))
        return contraction

    def launch():
        try:
            return app.state.sessions.create_emg_reference(
                patient_id=patient.id, device_id=device_id, therapist_id=user.id, patient_limits=dict(patient.limits),
                hold_rad=math.radians(HOLD_DEG), before_motion=before_motion)
        except SessionError as exc:
            raise HTTPException(exc.status, exc.message) from exc
        except ReferenceRunError as exc:
            raise HTTPException(409, str(exc)) from exc

    session = await run_in_threadpool(launch)

    def begin() -> EmgReference:
        row = start(db, patient_id=patient.id, user_id=user.id, device_id=device_id, session_id=session.id,
                    contraction=contraction or None)
        record(db, action="patient.emg_reference.create", actor=user, target_type="emg_reference", target_id=row.id,
               patient_id=patient.id, ip=client_ip(request))
        return row

    try:
        row = await asyncio.to_thread(begin)
    except BaseException:
        # No row, so no supervision: the exoskeleton must not hold the knee with nobody to stop it.
        session.runner.request_stop("EMG reference: it could not be recorded")
        raise
    progress = progress_of(app)
    progress.start(row.id, session_id=session.id)
    pool: ComputePool | None = getattr(app.state, "compute", None)
    if pool is None:
        pool = app.state.compute = ComputePool()
    task = asyncio.create_task(supervise(reference_id=row.id, session=session, pool=pool, db_factory=app.state.db,
                                         progress=progress))
    tasks = getattr(app.state, "background_tasks", None)
    if tasks is None:
        tasks = app.state.background_tasks = set()
    tasks.add(task)
    task.add_done_callback(tasks.discard)
    return _read(row, progress.get(row.id))


@router.get("/api/patients/{patient_id}/emg-references", response_model=list[EmgReferenceRead], responses={404: {}})
def list_route(patient_id: PathId, request: Request, db: Session = Depends(get_db), user: User = Depends(anyone)):
    """The patient's reference trials, newest first (the first done one is in use)."""
    patient = _patient(db, user, patient_id)
    # Progress before the rows: a trial ends by committing its row, then dropping its progress.
    progress = progress_of(request.app).snapshot()
    mark_stale(db, running_here=set(progress), patient_id=patient.id)
    rows = [_read(row, progress.get(row.id)) for row in history(db, patient_id=patient.id)]
    record(db, action="patient.emg_reference.read", actor=user, target_type="patient", target_id=patient.id,
           patient_id=patient.id, ip=client_ip(request))
    return rows


@router.get("/api/patients/{patient_id}/emg-references/{reference_id}", response_model=EmgReferenceRead,
            responses={404: {}})
def read_route(patient_id: PathId, reference_id: PathId, request: Request, db: Session = Depends(get_db),
               user: User = Depends(anyone)):
    """One reference trial, with its progress while it runs."""
    patient = _patient(db, user, patient_id)
    progress = progress_of(request.app).snapshot()  # before the row, as in list_route
    row = db.get(EmgReference, reference_id)
    if row is None or row.patient_id != patient.id:
        raise HTTPException(404, "unknown EMG reference")
    if mark_stale(db, running_here=set(progress), patient_id=patient.id):
        db.refresh(row)
    found = _read(row, progress.get(row.id))
    record(db, action="patient.emg_reference.read", actor=user, target_type="emg_reference", target_id=row.id,
           patient_id=patient.id, ip=client_ip(request))
    return found

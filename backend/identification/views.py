"""Routes of a patient's identifications.

``POST /api/patients/{patient_id}/identifications``  records (CSV text per
configuration) in; validated at once (422 naming the record and the row,
nothing stored), then fitted in the compute pool: 202 with the ``running`` row.
``POST /api/patients/{patient_id}/identifications/rig-run``  an identification
run on the simulated rig (configuration by configuration, see
:mod:`backend.identification.rig`) in the compute pool: 202 with the
``running`` row (``source`` ``"rig"``); its progress is on the row while it runs.
``POST /api/patients/{patient_id}/identifications/device-run``  seed 003's protocol
on a pneumatic rig over Zenoh (:mod:`backend.identification.device_run`): per
configuration a session of mode ``identification``, recorded and fitted from its
recording; every check before any motion (404 unknown patient or device, 409 a
device offline, busy, e-stopped or not a pneumatic rig with an identification
set-up, 422 a bad configuration or duration, an unstable force gain, an
excitation the patient's limits would clip) → 202 with the ``running`` row
(``source`` ``"device"``, its ``session_ids`` as they start).
``POST /api/identifications/{identification_id}/stop``  stop a device run at whatever
step it is (exciting, waiting for a pose, between configurations, fitting): it fails
with "stopped by <user> ..." and keeps its sessions. It, ``.../confirm-pose`` and a
device run's progress (on its row and in the history) work on any backend of the
site: the one that runs the run is asked over Zenoh (:mod:`backend.identification.remote`).
``GET  /api/patients/{patient_id}/identifications``  the history (trend view).
``GET  /api/identifications/{identification_id}``    one, with the fit's traces
(and ``progress`` while it runs: record k of n, stage, live samples).
``GET  /api/sessions/{session_id}/identification``  what a session of mode
``identification`` ran with (its review shows it): configuration, force gain kp,
the excitation's design and the force loop's check, its place in the device run.

Therapists assigned to the patient (and admins) identify; whoever may see the
patient may read. Every call is audited.
"""

from __future__ import annotations

import asyncio
import logging
from datetime import datetime
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Request
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.orm import Session

from backend.audit.service import record
from backend.auth.dependencies import client_ip, get_db, require_role, urgent
from backend.compute import ComputePool, ComputeUnavailable
from backend.identification.jobs import progress_queue, registry_of, relay
from backend.identification.models import Identification
from backend.identification.records import RecordError, parse_configuration
from backend.identification.remote import RunControl, ask_run
from backend.identification.rig import (
    DEFAULT_FIRST_CONFIGURATION,
    DEFAULT_RECORDS,
    MIN_DURATION_S,
    RigError,
    parameters_from_dict,
)
from backend.identification.device_run import MAX_DURATION_S as DEVICE_MAX_DURATION_S
from backend.identification.device_run import MIN_DURATION_S as DEVICE_MIN_DURATION_S
from backend.identification.device_run import DeviceRunPlan, RunStop, plan_job, supervise
from backend.identification.force_loop import DEFAULT_FORCE_GAIN
from backend.identification.subject import SubjectError, subject_from_dict
from backend.identification.service import (
    MAX_RECORDS,
    IdentificationInputError,
    finish,
    fit_job,
    history,
    parse_records,
    rig_job,
    run_of_session,
    session_excitation,
    start,
    subject_of,
)
from backend.ids import PathId
from backend.session.errors import SessionError
from backend.patient.service import PatientNotFound, visible_patient
from backend.timeutil import as_utc
from backend.user.models import ROLES, User

__all__ = ["router", "IdentificationCreate", "RigRunCreate", "IdentificationRead", "IdentificationSessionRead"]

#: Longest record of a simulated-rig run (the paper's 20 s, with room).
MAX_RIG_DURATION_S = 60.0
#: Longest the stop route waits for the run to end (its session's stop, the rig set back, the row stored) [s].
STOP_WAIT_S = 10.0

log = logging.getLogger(__name__)
router = APIRouter(tags=["identification"])
anyone = require_role(*ROLES)
carers = require_role("admin", "therapist")


class RecordUpload(BaseModel):
    model_config = ConfigDict(extra="forbid")

    configuration: str = Field(min_length=1, max_length=64, description="1-4 of Table 1, or custom:th1,th2,th3 (deg)")
    csv: str = Field(min_length=1, description="columns t_s,force_N,displacement_m")


class IdentificationCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    records: list[RecordUpload] = Field(min_length=1, max_length=MAX_RECORDS)
    subject: dict[str, float] | None = Field(default=None, description="overrides of the subject data from the profile")


class RigRunCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    configurations: list[str] | None = Field(
        default=None, min_length=1, max_length=MAX_RECORDS,
        description="in order (1-4 of Table 1, or custom:th1,th2,th3); none: start with 2 and follow the suggestions for 4 records",
    )
    duration_s: float = Field(ge=MIN_DURATION_S, le=MAX_RIG_DURATION_S, description="length of each record (the paper: 20 s) at 1 kHz")
    truth: dict[str, float] | None = Field(default=None, description="the simulated patient's K1..K3, C1..C3, J1..J3; none: Table 3 nominal")
    subject: dict[str, float] | None = Field(default=None, description="overrides of the subject data from the profile")
    seed: int = Field(default=0, ge=0, le=2**31 - 1)


class DeviceRunCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    device_id: str = Field(min_length=1, max_length=64, description="a pneumatic rig with an identification set-up")
    configurations: list[int | str] = Field(
        default=[1, 2, 3, 4], min_length=1, max_length=MAX_RECORDS,
        description="in order: 1-4 of Table 1 (or custom:th1,th2,th3 in deg); one session each")
    duration_s: float = Field(default=20.0, ge=DEVICE_MIN_DURATION_S, le=DEVICE_MAX_DURATION_S,
                              description="each configuration's excitation [s] (the paper: 20 s)")
    force_gain: float = Field(default=DEFAULT_FORCE_GAIN, ge=0.0, le=50.0,
                              description="the rig's force-loop gain kp (checked against its stable region per configuration)")
    subject: dict[str, float] | None = Field(default=None, description="overrides of the subject data from the profile")
    seed: int = Field(default=0, ge=0, le=2**31 - 1, description="seed of the random excitations")
    confirm_pose: bool | None = Field(
        default=None, description="wait for POST .../confirm-pose before each configuration; none: on a real rig, not on a simulated one")


class IdentificationRead(BaseModel):
    id: int
    patient_id: int
    created_by: int
    created_at: datetime
    finished_at: datetime | None
    source: str
    status: str
    error: str | None
    configurations: list[str]
    result: dict[str, Any] | None
    session_ids: list[str] | None = Field(default=None, description="a device run's sessions (mode identification), in order")
    parameters: dict[str, dict[str, Any]] | None = Field(
        default=None, description="once done: K1..J3, each {value, std, identifiable, unit} (the result's parameters)")
    progress: dict[str, Any] | None = Field(default=None, description="while running: record, records, configuration, stage, fraction, overall, live")


def _read(row: Identification, *, traces: bool, progress: dict | None = None) -> IdentificationRead:
    result = row.result
    if result is not None and not traces:
        result = {k: v for k, v in result.items() if k != "fit"} | {
            "fit": {k: v for k, v in result.get("fit", {}).items() if k != "records"}
        }
    return IdentificationRead(
        id=row.id,
        patient_id=row.patient_id,
        created_by=row.created_by,
        created_at=as_utc(row.created_at),
        finished_at=as_utc(row.finished_at) if row.finished_at else None,
        source=row.source,
        status=row.status,
        error=row.error,
        configurations=list(row.configurations),
        result=result,
        session_ids=list(row.session_ids) if row.session_ids is not None else None,
        parameters=(row.result or {}).get("parameters"),
        progress=progress if row.status == "running" else None,
    )


def _patient(db: Session, user: User, patient_id: int, *, treat: bool = False):
    try:
        return visible_patient(db, user=user, patient_id=patient_id, treat=treat)
    except PatientNotFound as exc:
        raise HTTPException(404, "unknown patient") from exc


async def _fit_and_store(request: Request, identification_id: int, items: list[tuple[str, str]], subject: dict) -> None:
    pool: ComputePool = request.app.state.compute
    db_factory = request.app.state.db
    try:
        result = await pool.run(fit_job, items, subject)
        error = None
    except (IdentificationInputError, ComputeUnavailable) as exc:
        result, error = None, str(exc)
    except Exception as exc:  # a fit that blew up must still end its row, and say so
        log.exception("identification %s failed", identification_id)
        result, error = None, f"the fit failed ({type(exc).__name__})"

    def store() -> None:
        with db_factory.session() as db:
            finish(db, identification_id=identification_id, result=result, error=error)

    await asyncio.to_thread(store)


@router.post("/api/patients/{patient_id}/identifications", status_code=202, response_model=IdentificationRead, responses={404: {}})
async def create_route(
    patient_id: PathId, spec: IdentificationCreate, request: Request, db: Session = Depends(get_db), user: User = Depends(carers)
):
    items = [(r.configuration, r.csv) for r in spec.records]

    def begin() -> tuple[Identification, dict]:
        patient = _patient(db, user, patient_id, treat=True)
        try:
            subject = subject_of(patient, spec.subject)
            parse_records(items)  # every check before anything is stored
        except IdentificationInputError as exc:
            raise HTTPException(422, str(exc)) from None
        row = start(db, patient=patient, user_id=user.id, source="upload", configurations=[c for c, _ in items],
                    backend_node=request.app.state.node_id)
        record(db, action="patient.identification.create", actor=user, target_type="identification", target_id=row.id,
               patient_id=patient.id, ip=client_ip(request))
        return row, subject

    row, subject = await asyncio.to_thread(begin)
    task = asyncio.create_task(_fit_and_store(request, row.id, items, subject))
    request.app.state.background_tasks.add(task)
    task.add_done_callback(request.app.state.background_tasks.discard)
    return _read(row, traces=False)


async def _rig_and_store(request: Request, identification_id: int, plan: dict, subject: dict) -> None:
    pool: ComputePool = request.app.state.compute
    db_factory = request.app.state.db
    registry = registry_of(request.app)
    configurations = None
    try:
        channel = await asyncio.to_thread(progress_queue)
        job = asyncio.ensure_future(pool.run(rig_job, plan, subject, channel))
        relaying = asyncio.create_task(relay(channel, registry, identification_id, job))
        try:
            result = await job
        finally:
            await relaying
        error = None
        configurations = result.get("rig", {}).get("configurations")
    except (IdentificationInputError, ComputeUnavailable) as exc:
        result, error = None, str(exc)
    except Exception as exc:  # a run that blew up must still end its row, and say so
        log.exception("identification rig run %s failed", identification_id)
        result, error = None, f"the rig run failed ({type(exc).__name__})"

    def store() -> None:
        with db_factory.session() as db:
            finish(db, identification_id=identification_id, result=result, error=error, configurations=configurations)

    try:
        await asyncio.to_thread(store)
    finally:
        registry.finish(identification_id)


@router.post("/api/patients/{patient_id}/identifications/rig-run", status_code=202, response_model=IdentificationRead,
             responses={404: {}})
async def rig_run_route(
    patient_id: PathId, spec: RigRunCreate, request: Request, db: Session = Depends(get_db), user: User = Depends(carers)
):
    """Identify on the simulated rig: per configuration, a designed random force, guarded, recorded, fitted (pooled)."""
    try:
        configurations = None if spec.configurations is None else [parse_configuration(c).label for c in spec.configurations]
        if spec.truth is not None:
            parameters_from_dict(spec.truth)
    except (RecordError, RigError) as exc:
        raise HTTPException(422, str(exc)) from None
    plan = {"configurations": configurations, "duration_s": spec.duration_s, "truth": spec.truth, "seed": spec.seed}
    planned = configurations or [DEFAULT_FIRST_CONFIGURATION]

    def begin() -> tuple[Identification, dict]:
        patient = _patient(db, user, patient_id, treat=True)
        try:
            subject = subject_of(patient, spec.subject)
            subject_from_dict(subject)
        except (IdentificationInputError, SubjectError) as exc:
            raise HTTPException(422, str(exc)) from None
        row = start(db, patient=patient, user_id=user.id, source="rig", configurations=planned,
                    backend_node=request.app.state.node_id)
        record(db, action="patient.identification.create", actor=user, target_type="identification", target_id=row.id,
               patient_id=patient.id, ip=client_ip(request))
        return row, subject

    row, subject = await asyncio.to_thread(begin)
    registry = registry_of(request.app)
    registry.start(row.id, records=len(configurations) if configurations else DEFAULT_RECORDS, configuration=planned[0])
    task = asyncio.create_task(_rig_and_store(request, row.id, plan, subject))
    request.app.state.background_tasks.add(task)
    task.add_done_callback(request.app.state.background_tasks.discard)
    return _read(row, traces=False, progress=registry.get(row.id))


def _device_for_run(app, device_id: str) -> dict:
    """The rig's fresh info, or the HTTPException that says why it cannot run (nothing moves)."""
    from backend.session.kinds.identification import check_device

    record = app.state.devices.get(device_id)
    if record is None:
        raise HTTPException(404, f"unknown device {device_id!r}")
    if not record.online:
        raise HTTPException(409, f"device {device_id!r} is offline")
    info = app.state.devices.refresh_info(device_id)
    if info is None:
        raise HTTPException(409, f"device {device_id!r} does not answer")
    try:
        check_device(info)
    except SessionError as exc:
        raise HTTPException(exc.status, f"device {device_id!r}: {exc.message}") from None
    if record.busy_session_id is not None:
        raise HTTPException(409, f"device {device_id!r} is busy with session {record.busy_session_id}")
    if info.get("status", {}).get("estop_latched"):
        raise HTTPException(409, f"device {device_id!r} has its e-stop latched; re-arm it first")
    return info


@router.post("/api/patients/{patient_id}/identifications/device-run", status_code=202, response_model=IdentificationRead,
             responses={404: {}, 409: {}, 422: {}})
async def device_run_route(
    patient_id: PathId, spec: DeviceRunCreate, request: Request, db: Session = Depends(get_db), user: User = Depends(carers)
):
    """Identify on the pneumatic rig over Zenoh: per configuration a recorded session of random force, then the pooled fit."""
    app = request.app
    try:
        labels = [parse_configuration(c).label for c in spec.configurations]
    except RecordError as exc:
        raise HTTPException(422, f"configurations: {exc}") from None
    patient = await asyncio.to_thread(_patient, db, user, patient_id, treat=True)
    try:
        subject = subject_of(patient, spec.subject)
        subject_from_dict(subject)
    except (IdentificationInputError, SubjectError) as exc:
        raise HTTPException(422, str(exc)) from None
    if spec.device_id in _runs_by_device(app):
        raise HTTPException(409, f"device {spec.device_id!r} is busy with identification {_runs_by_device(app)[spec.device_id]}")
    info = await asyncio.to_thread(_device_for_run, app, spec.device_id)
    pool: ComputePool = app.state.compute
    limits = dict(patient.limits)
    # Every configuration's excitation checked now, at the nominal leg: a run refused for
    # one of them is refused before the first moves (later designs are checked again).
    for k, label in enumerate(dict.fromkeys(labels)):
        try:
            await pool.run(plan_job, info, limits, subject, label, estimate=None, rel_std=None,
                           duration_s=spec.duration_s, seed=spec.seed + k + 1, force_gain=spec.force_gain)
        except SessionError as exc:
            raise HTTPException(exc.status, exc.message) from None
        except ComputeUnavailable as exc:
            raise HTTPException(503, str(exc)) from None

    def begin() -> Identification:
        row = start(db, patient=patient, user_id=user.id, source="device", configurations=labels,
                    backend_node=request.app.state.node_id)
        row.session_ids = []
        record(db, action="patient.identification.create", actor=user, target_type="identification", target_id=row.id,
               patient_id=patient.id, ip=client_ip(request))
        return row

    runs = _runs_by_device(app)
    if spec.device_id in runs:  # the rig is a run's from its first check to its last fit, sessions or not
        raise HTTPException(409, f"device {spec.device_id!r} is busy with identification {runs[spec.device_id]}")
    runs[spec.device_id] = 0  # claimed now (no await since the check): a second request meets it
    try:
        row = await asyncio.to_thread(begin)
    except BaseException:
        runs.pop(spec.device_id, None)
        raise
    runs[spec.device_id] = row.id
    plan = DeviceRunPlan(identification_id=row.id, patient_id=patient.id, therapist_id=user.id, device_id=spec.device_id,
                         configurations=tuple(labels), duration_s=spec.duration_s, seed=spec.seed,
                         force_gain=spec.force_gain, patient_limits=limits, subject=subject, device_info=info,
                         confirm_pose=(not info.get("simulated")) if spec.confirm_pose is None else spec.confirm_pose)
    registry = registry_of(app)
    registry.start(row.id, records=len(labels), configuration=labels[0])
    stops = _stops(app)
    stops[row.id] = RunStop()
    task = asyncio.create_task(supervise(plan, sessions=app.state.sessions, devices=app.state.devices, pool=pool,
                                         db_factory=app.state.db, registry=registry, zenoh_session=app.state.zenoh,
                                         confirms=_confirms(app), stop=stops[row.id]))
    app.state.background_tasks.add(task)
    task.add_done_callback(app.state.background_tasks.discard)
    task.add_done_callback(lambda _t, device_id=spec.device_id: runs.pop(device_id, None))
    task.add_done_callback(lambda _t, rid=row.id: stops.pop(rid, None))
    # Its stop and pose confirmation from any backend of the site (behind one origin, the
    # therapist's next request may reach another): backend.identification.remote.
    control = RunControl(app.state.zenoh, site=app.state.settings.site, identification_id=row.id,
                         loop=asyncio.get_running_loop(), handle=lambda request, rid=row.id: _take_remote(app, rid, request))
    task.add_done_callback(lambda _t: control.close())
    return _read(row, traces=False, progress=registry.get(row.id))


async def _take_remote(app, identification_id: int, request: dict) -> dict:
    """A stop, a pose confirmation or a progress poll that another backend of the site sent to this run
    (its user checked there)."""
    if request["type"] == "progress":
        return {"ok": True, "progress": registry_of(app).get(identification_id)}
    if request["type"] == "stop":
        ok = _request_stop(app, identification_id, request["reason"])
        return {"ok": True} if ok else {"ok": False, "status": 409, "error": NOTHING_TO_STOP}
    ok = _confirm(app, identification_id)
    return {"ok": True} if ok else {"ok": False, "status": 409, "error": NOT_WAITING_FOR_POSE}


#: How long a poll of another backend's device run waits for its progress [s].
PROGRESS_ASK_S = 1.0
NOTHING_TO_STOP = "this identification is not a device run in progress: there is nothing to stop"
NOT_WAITING_FOR_POSE = "this identification is not waiting for a pose to be confirmed"


def _request_stop(app, identification_id: int, reason: str) -> bool:
    """Stop this backend's device run ``identification_id`` (in the event loop's thread); False if it runs none."""
    stop = _stops(app).get(identification_id)
    if stop is None:
        return False
    if stop.request(reason):  # the supervision waits on it in this thread
        registry_of(app).update(identification_id, {"stopping": stop.reason})
    return True


def _confirm(app, identification_id: int) -> bool:
    """Confirm the pose this backend's device run waits for (in the event loop's thread); False if none waits."""
    registry = registry_of(app)
    waiting = _confirms(app).get(identification_id)
    progress = registry.get(identification_id)
    if waiting is None or progress is None or progress.get("stage") != "confirm-pose":
        return False
    waiting.set()
    registry.update(identification_id, {"stage": "setting-up"})
    return True


def _remote_progress(app, db: Session, row: Identification) -> dict | None:
    """The progress of ``row`` when another backend of the site runs it as a device run, else None.

    Behind one origin a page's reads reach any backend, so one that does not run the run
    asks the one that does. Without an answer the row is read again: the run may have
    ended since (then it is no longer ``running``, and no progress is wanted).
    """
    if row.status != "running" or row.source != "device":
        return None
    answer = ask_run(app.state.zenoh, site=app.state.settings.site, identification_id=row.id,
                     request={"type": "progress"}, timeout_s=PROGRESS_ASK_S)
    progress = answer.get("progress") if answer and answer.get("ok") else None
    if progress is None:
        db.refresh(row)
    return progress


async def _ask_running_backend(app, identification_id: int, request: dict) -> dict | None:
    """Ask the backend of this site that runs the device run (not this one); its answer, None if none."""
    return await asyncio.to_thread(ask_run, app.state.zenoh, site=app.state.settings.site,
                                   identification_id=identification_id, request=request)


async def _wait_ended(db: Session, row: Identification, timeout_s: float) -> None:
    """Wait until the run another backend runs has stored its end (at most ``timeout_s``)."""
    deadline = asyncio.get_running_loop().time() + timeout_s
    while asyncio.get_running_loop().time() < deadline:
        await asyncio.to_thread(db.refresh, row)
        if row.status != "running":
            return
        await asyncio.sleep(0.1)


def _runs_by_device(app) -> dict:
    """The device runs in progress, identification id by device id (one per app)."""
    runs = getattr(app.state, "identification_runs", None)
    if runs is None:
        runs = app.state.identification_runs = {}
    return runs


def _stops(app) -> dict:
    """The stop handle of each device run in progress, by identification id (one per app)."""
    stops = getattr(app.state, "identification_stops", None)
    if stops is None:
        stops = app.state.identification_stops = {}
    return stops


def _confirms(app) -> dict:
    """The device runs waiting for a pose confirmation, by identification id (one per app)."""
    confirms = getattr(app.state, "identification_confirms", None)
    if confirms is None:
        confirms = app.state.identification_confirms = {}
    return confirms


@router.post("/api/identifications/{identification_id}/confirm-pose", response_model=IdentificationRead,
             responses={404: {}, 409: {}})
async def confirm_pose_route(identification_id: PathId, request: Request, db: Session = Depends(get_db),
                             user: User = Depends(carers)):
    """The therapist has set the leg to the configuration's angles: the rig may set up and excite it."""
    registry = registry_of(request.app)

    def check() -> Identification:
        row = db.get(Identification, identification_id)
        if row is None:
            raise HTTPException(404, "unknown identification")
        _patient(db, user, row.patient_id, treat=True)
        return row

    row = await asyncio.to_thread(check)
    # In the event loop's thread, as the run's supervision waits on it; or at the backend that runs it.
    if identification_id in _stops(request.app):
        if not _confirm(request.app, identification_id):
            raise HTTPException(409, NOT_WAITING_FOR_POSE)
    else:
        remote = row.status == "running" and row.source == "device"
        answer = await _ask_running_backend(request.app, identification_id, {"type": "confirm"}) if remote else None
        if answer is None or not answer.get("ok"):
            raise HTTPException(409, (answer or {}).get("error") or NOT_WAITING_FOR_POSE)

    def confirmed() -> IdentificationRead:
        record(db, action="patient.identification.confirm_pose", actor=user, target_type="identification",
               target_id=row.id, patient_id=row.patient_id, ip=client_ip(request))
        return _read(row, traces=False, progress=registry.get(identification_id))

    return await asyncio.to_thread(confirmed)


@router.post("/api/identifications/{identification_id}/stop", response_model=IdentificationRead, responses={404: {}, 409: {}})
@urgent
async def stop_route(identification_id: PathId, request: Request, db: Session = Depends(get_db), user: User = Depends(carers)):
    """Stop a device run now, whatever it is doing: exciting a configuration, waiting for a pose, designing, fitting.

    The configuration being excited is stopped (its session ends ``stopped``
    with this reason), nothing moves after it, a pending fit is abandoned; the
    identification fails with "stopped by <user> <at which step>" and keeps its
    sessions. Answers once the run has ended (at most :data:`STOP_WAIT_S`; the
    row may still be ``running`` after that, its stop under way).
    """
    registry = registry_of(request.app)

    def check() -> Identification:
        row = db.get(Identification, identification_id)
        if row is None:
            raise HTTPException(404, "unknown identification")
        _patient(db, user, row.patient_id, treat=True)
        return row

    row = await asyncio.to_thread(check)
    if row.status != "running" or row.source != "device":
        raise HTTPException(409, NOTHING_TO_STOP)
    reason = f"stopped by {user.username}"
    stop = _stops(request.app).get(identification_id)
    if stop is not None:  # this backend runs it
        _request_stop(request.app, identification_id, reason)
        try:
            await asyncio.wait_for(stop.ended.wait(), STOP_WAIT_S)
        except TimeoutError:
            pass
    else:  # another backend of the site runs it, or none does any more
        answer = await _ask_running_backend(request.app, identification_id, {"type": "stop", "reason": reason})
        if answer is None or not answer.get("ok"):
            raise HTTPException(409, (answer or {}).get("error") or NOTHING_TO_STOP)
        await _wait_ended(db, row, STOP_WAIT_S)

    def answer() -> IdentificationRead:
        record(db, action="patient.identification.stop", actor=user, target_type="identification", target_id=row.id,
               patient_id=row.patient_id, ip=client_ip(request))
        db.refresh(row)
        return _read(row, traces=False, progress=registry.get(identification_id))

    return await asyncio.to_thread(answer)


@router.get("/api/patients/{patient_id}/identifications", response_model=list[IdentificationRead], responses={404: {}})
def list_route(patient_id: PathId, request: Request, db: Session = Depends(get_db), user: User = Depends(anyone)):
    patient = _patient(db, user, patient_id)
    registry = registry_of(request.app)
    # Progress before the rows: a run ends by committing its row, then dropping its
    # progress, so a row read after its progress is never "running" without one.
    progress = registry.snapshot()
    rows = []
    for row in history(db, patient_id=patient.id):
        found = progress.get(row.id)
        if found is None:
            found = _remote_progress(request.app, db, row)
        rows.append(_read(row, traces=False, progress=found))
    record(db, action="patient.identification.read", actor=user, target_type="patient", target_id=patient.id,
           patient_id=patient.id, ip=client_ip(request))
    return rows


class IdentificationSessionRead(BaseModel):
    """What one session of mode ``identification`` ran with (:func:`backend.identification.service.session_excitation`)."""

    session_id: str
    configuration: dict[str, Any] | None = Field(description="label and angles_deg (θ1, θ2, θ3) [deg]")
    force_gain_kp: float | None = Field(description="the rig's force-loop gain kp [N/N]: target = r + kp (r - F)")
    duration_s: float | None
    seed: int | None
    design: dict[str, Any] | None = Field(
        description="band_hz, target_peak_m, predicted_peak_m, peak_force_N, n_samples, period_s")
    force_loop: dict[str, Any] | None = Field(
        description="kp_max, spectral_radius, force_pole_abs, tau_a_s, air_stiffness_N_per_m")
    limits: dict[str, Any] | None = Field(description="max_force_N, safe_band_m, stroke_m")
    run: dict[str, Any] | None = Field(description="identification_id, status, record, records, fit_percent")
    source: str = Field(description="recording, or session row when the recording is gone")


@router.get("/api/sessions/{session_id}/identification", response_model=IdentificationSessionRead, responses={404: {}})
def session_route(session_id: str, request: Request, db: Session = Depends(get_db), user: User = Depends(anyone)):
    """An identification session's configuration, force gain and excitation, read from its recording and row."""
    from backend.recording.reader import RecordingError, open_recording
    from backend.session.service import visible_session_record

    try:
        row = visible_session_record(db, user=user, session_id=session_id)
    except PatientNotFound as exc:
        raise HTTPException(404, f"unknown session {session_id!r}") from exc
    if row.mode != "identification":
        raise HTTPException(404, f"session {session_id} is not an identification session (mode {row.mode})")
    metadata = None
    if row.recording_path:
        try:
            metadata = open_recording(row.recording_path).metadata  # the head only: no frame is read
        except (RecordingError, OSError):
            pass  # gone or unreadable: the row and the run still say most of it
    run = run_of_session(db, patient_id=row.patient_id, session_id=session_id)
    found = IdentificationSessionRead(**session_excitation(session_id=session_id, metadata=metadata, gains=row.gains, run=run))
    record(db, action="patient.identification.read", actor=user, target_type="session", target_id=session_id,
           patient_id=row.patient_id, ip=client_ip(request))
    return found


@router.get("/api/identifications/{identification_id}", response_model=IdentificationRead, responses={404: {}})
def read_route(identification_id: PathId, request: Request, db: Session = Depends(get_db), user: User = Depends(anyone)):
    progress = registry_of(request.app).get(identification_id)  # before the row (see list_route)
    row = db.get(Identification, identification_id)
    if row is None:
        raise HTTPException(404, "unknown identification")
    _patient(db, user, row.patient_id)  # 404 too when the patient is not the user's to see
    if progress is None:
        progress = _remote_progress(request.app, db, row)
    found = _read(row, traces=True, progress=progress)
    record(db, action="patient.identification.read", actor=user, target_type="identification", target_id=row.id,
           patient_id=row.patient_id, ip=client_ip(request))
    return found

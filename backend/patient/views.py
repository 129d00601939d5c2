"""Routes of ``/api/patients``.  Every read of a record is audited."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Query, Request, Response
from pydantic import TypeAdapter
from sqlalchemy.orm import Session

from backend.audit.service import record
from backend.ids import PathId
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.patient.models import Patient
from backend.patient.schemas import (
    AnthropometricsUpdate,
    Assignments,
    Limits,
    PatientCreate,
    PatientRead,
    PatientSummary,
    PatientUpdate,
    TimelineItem,
)
from backend.patient.service import (
    AssignmentError,
    PatientNotFound,
    create_patient,
    list_patients,
    read_model,
    set_assignments,
    timeline,
    update_patient,
    visible_patient,
)
from backend.user.models import ROLES, User

router = APIRouter(prefix="/api/patients", tags=["patients"])
anyone = require_role(*ROLES)
carers = require_role("admin", "therapist")
admin_only = require_role("admin")


_SUMMARIES = TypeAdapter(list[PatientSummary])


def _json(body: bytes | str) -> Response:
    # The two busiest routes serialise their models themselves: given the models,
    # FastAPI would validate them once more against response_model first.
    return Response(body, media_type="application/json")


def _patient(db: Session, user: User, patient_id: int, *, treat: bool = False) -> Patient:
    try:
        return visible_patient(db, user=user, patient_id=patient_id, treat=treat)
    except PatientNotFound as exc:
        raise HTTPException(404, "unknown patient") from exc


@router.get("", response_model=list[PatientSummary])
def list_route(request: Request, q: str | None = Query(default=None, max_length=100), db: Session = Depends(get_db), user: User = Depends(anyone)):
    summaries = list_patients(db, user=user, query=q)
    record(db, action="patient.list", actor=user, target_type="patient", ip=client_ip(request))
    return _json(_SUMMARIES.dump_json(summaries))


@router.post("", status_code=201, response_model=PatientRead)
def create_route(spec: PatientCreate, request: Request, db: Session = Depends(get_db), user: User = Depends(carers)):
    patient = create_patient(db, user=user, spec=spec)
    record(db, action="patient.create", actor=user, target_type="patient", target_id=patient.id, patient_id=patient.id, ip=client_ip(request))
    return read_model(db, patient)


@router.get("/{patient_id}", response_model=PatientRead, responses={404: {}})
def read_route(patient_id: PathId, request: Request, db: Session = Depends(get_db), user: User = Depends(anyone)):
    patient = _patient(db, user, patient_id)
    found = read_model(db, patient)  # before the audit entry's commit: one transaction
    record(db, action="patient.read", actor=user, target_type="patient", target_id=patient.id, patient_id=patient.id, ip=client_ip(request))
    return _json(found.model_dump_json())


@router.patch("/{patient_id}", response_model=PatientRead, responses={404: {}})
def update_route(patient_id: PathId, spec: PatientUpdate, request: Request, db: Session = Depends(get_db), user: User = Depends(carers)):
    patient = _patient(db, user, patient_id, treat=True)
    try:
        update_patient(db, patient=patient, spec=spec)
    except ValueError as exc:
        db.rollback()
        raise HTTPException(422, str(exc)) from exc
    record(db, action="patient.update", actor=user, target_type="patient", target_id=patient.id, patient_id=patient.id, ip=client_ip(request))
    return read_model(db, patient)


@router.put("/{patient_id}/anthropometrics", response_model=PatientRead, responses={404: {}})
def anthropometrics_route(patient_id: PathId, spec: AnthropometricsUpdate, request: Request, db: Session = Depends(get_db), user: User = Depends(carers)):
    patient = _patient(db, user, patient_id, treat=True)
    patient.anthropometrics = {"source": "edited", "segments": {k: v.model_dump() for k, v in spec.segments.items()}}
    record(db, action="patient.anthropometrics.update", actor=user, target_type="patient", target_id=patient.id, patient_id=patient.id, ip=client_ip(request))
    return read_model(db, patient)


@router.put("/{patient_id}/limits", response_model=PatientRead, responses={404: {}})
def limits_route(patient_id: PathId, spec: Limits, request: Request, db: Session = Depends(get_db), user: User = Depends(carers)):
    patient = _patient(db, user, patient_id, treat=True)
    patient.limits = spec.model_dump(mode="json")
    record(db, action="patient.limits.update", actor=user, target_type="patient", target_id=patient.id, patient_id=patient.id, ip=client_ip(request))
    return read_model(db, patient)


@router.put("/{patient_id}/assignments", response_model=PatientRead, responses={404: {}})
def assignments_route(patient_id: PathId, spec: Assignments, request: Request, db: Session = Depends(get_db), user: User = Depends(admin_only)):
    patient = _patient(db, user, patient_id)
    try:
        set_assignments(db, patient=patient, spec=spec)
    except AssignmentError as exc:
        db.rollback()
        raise HTTPException(422, str(exc)) from exc
    record(db, action="patient.assignments.update", actor=user, target_type="patient", target_id=patient.id, patient_id=patient.id, ip=client_ip(request))
    return read_model(db, patient)


@router.get("/{patient_id}/timeline", response_model=list[TimelineItem], responses={404: {}})
def timeline_route(patient_id: PathId, request: Request, db: Session = Depends(get_db), user: User = Depends(anyone)):
    patient = _patient(db, user, patient_id)
    items = timeline(db, patient=patient)
    record(db, action="patient.timeline.read", actor=user, target_type="patient", target_id=patient.id, patient_id=patient.id, ip=client_ip(request))
    return items

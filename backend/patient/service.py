"""Patients and who may see them.

Access rule, in one place: an admin sees every patient; a therapist sees and
treats the patients assigned to them; a viewer reads the patients shared with
them.  Anyone else gets "not found", so ids do not reveal who exists.
"""

from __future__ import annotations

from sqlalchemy import delete, or_, select
from sqlalchemy.orm import Session

from backend.audit.models import AuditEntry
from backend.patient.anthropometrics import SOURCE, estimate_segments
from backend.patient.models import Patient, PatientAssignment
from backend.patient.schemas import (
    Assignments,
    PatientCreate,
    PatientRead,
    PatientSummary,
    PatientUpdate,
    TimelineItem,
    default_limits,
)
from backend.session.models import SessionRecord
from backend.timeutil import as_utc
from backend.user.models import User

__all__ = ["PatientNotFound", "AssignmentError", "visible_patient", "list_patients", "create_patient",
           "update_patient", "set_assignments", "read_model", "summary_models", "timeline"]


class PatientNotFound(Exception):
    pass


class AssignmentError(ValueError):
    pass


def _assignments(db: Session, patient_ids: list[int]) -> dict[int, dict[str, list[int]]]:
    """``{patient_id: {"therapist": [...], "viewer": [...]}}`` in one query (no N+1)."""
    found: dict[int, dict[str, list[int]]] = {pid: {"therapist": [], "viewer": []} for pid in patient_ids}
    if patient_ids:
        rows = db.execute(
            select(PatientAssignment.patient_id, PatientAssignment.kind, PatientAssignment.user_id)
            .where(PatientAssignment.patient_id.in_(patient_ids))
            .order_by(PatientAssignment.user_id)
        )
        for patient_id, kind, user_id in rows:
            found[patient_id][kind].append(user_id)
    return found


def visible_patient(db: Session, *, user: User, patient_id: int, treat: bool = False) -> Patient:
    """The patient if ``user`` may see it (``treat``: may change it or run sessions).

    Raises
    ------
    PatientNotFound
        If it does not exist or ``user`` may not see (or treat) it.
    """
    patient = db.get(Patient, patient_id)
    if patient is None:
        raise PatientNotFound(patient_id)
    if user.role == "admin":
        return patient
    kind = "therapist" if (treat or user.role == "therapist") else "viewer"
    assigned = db.scalar(
        select(PatientAssignment.id).where(
            PatientAssignment.patient_id == patient_id, PatientAssignment.user_id == user.id, PatientAssignment.kind == kind
        )
    )
    if assigned is not None and user.role in ("therapist", "viewer"):
        return patient
    raise PatientNotFound(patient_id)


def list_patients(db: Session, *, user: User, query: str | None = None, limit: int = 200) -> list[Patient]:
    statement = select(Patient)
    if user.role != "admin":
        kind = "therapist" if user.role == "therapist" else "viewer"
        statement = statement.join(PatientAssignment, PatientAssignment.patient_id == Patient.id).where(
            PatientAssignment.user_id == user.id, PatientAssignment.kind == kind
        )
    if query:
        statement = statement.where(or_(Patient.name.ilike(f"%{query}%")))
    return list(db.scalars(statement.order_by(Patient.name).limit(limit)))


def create_patient(db: Session, *, user: User, spec: PatientCreate) -> Patient:
    """Create a patient with estimated anthropometrics and default limits; a therapist
    who creates one is assigned to it."""
    patient = Patient(
        **spec.model_dump(),
        anthropometrics={"source": SOURCE, "segments": estimate_segments(height_m=spec.height_m, mass_kg=spec.mass_kg)},
        limits=default_limits(),
    )
    db.add(patient)
    db.flush()
    if user.role == "therapist":
        db.add(PatientAssignment(patient_id=patient.id, user_id=user.id, kind="therapist"))
    db.flush()
    return patient


def update_patient(db: Session, *, patient: Patient, spec: PatientUpdate) -> Patient:
    for name, value in spec.model_dump(exclude_unset=True).items():
        if value is None:
            raise ValueError(f"{name} cannot be empty")
        setattr(patient, name, value)
    if patient.anthropometrics.get("source") == SOURCE and ({"height_m", "mass_kg"} & spec.model_fields_set):
        # Estimated values follow the body; edited ones are the clinician's and stay.
        patient.anthropometrics = {"source": SOURCE, "segments": estimate_segments(height_m=patient.height_m, mass_kg=patient.mass_kg)}
    db.flush()
    return patient


def set_assignments(db: Session, *, patient: Patient, spec: Assignments) -> None:
    users = {u.id: u for u in db.scalars(select(User).where(User.id.in_(spec.therapist_ids + spec.viewer_ids)))}
    for uid in spec.therapist_ids:
        if uid not in users or users[uid].role != "therapist":
            raise AssignmentError(f"user {uid} is not a therapist")
    for uid in spec.viewer_ids:
        if uid not in users:
            raise AssignmentError(f"unknown user {uid}")
    db.execute(delete(PatientAssignment).where(PatientAssignment.patient_id == patient.id))
    for uid in sorted(set(spec.therapist_ids)):
        db.add(PatientAssignment(patient_id=patient.id, user_id=uid, kind="therapist"))
    for uid in sorted(set(spec.viewer_ids)):
        db.add(PatientAssignment(patient_id=patient.id, user_id=uid, kind="viewer"))
    db.flush()


def summary_models(db: Session, patients: list[Patient]) -> list[PatientSummary]:
    assigned = _assignments(db, [p.id for p in patients])
    return [
        PatientSummary(
            id=p.id,
            name=p.name,
            birth_date=p.birth_date,
            sex=p.sex,
            therapist_ids=assigned[p.id]["therapist"],
            updated_at=p.updated_at,
        )
        for p in patients
    ]


def read_model(db: Session, patient: Patient) -> PatientRead:
    assigned = _assignments(db, [patient.id])[patient.id]
    return PatientRead(
        id=patient.id,
        name=patient.name,
        birth_date=patient.birth_date,
        sex=patient.sex,
        therapist_ids=assigned["therapist"],
        updated_at=patient.updated_at,
        height_m=patient.height_m,
        mass_kg=patient.mass_kg,
        notes=patient.notes,
        viewer_ids=assigned["viewer"],
        anthropometrics=patient.anthropometrics,
        limits=patient.limits,
    )


def timeline(db: Session, *, patient: Patient) -> list[TimelineItem]:
    """Creation, sessions and limit changes, newest first (from the records and the audit log)."""
    items = [TimelineItem(kind="created", at=as_utc(patient.created_at), title="Profile created")]
    for s in db.scalars(select(SessionRecord).where(SessionRecord.patient_id == patient.id)):
        items.append(
            TimelineItem(kind="session", at=as_utc(s.started_at), title=f"{s.mode} session on {s.device_id} ({s.state})", session_id=s.id)
        )
    changes = db.scalars(
        select(AuditEntry).where(AuditEntry.patient_id == patient.id, AuditEntry.action == "patient.limits.update")
    )
    for entry in changes:
        items.append(TimelineItem(kind="limits_changed", at=as_utc(entry.at), title=f"Limits changed by {entry.actor_username}"))
    return sorted(items, key=lambda item: item.at, reverse=True)

"""Patients and who may see them.

Access rule, in one place: an admin sees every patient; a therapist sees and
treats the patients assigned to them; a viewer reads the patients shared with
them.  Anyone else gets "not found", so ids do not reveal who exists.
"""

from __future__ import annotations

import functools

from sqlalchemy import and_, bindparam, delete, exists, select
from sqlalchemy.orm import Session, aliased

from backend.audit.models import AuditEntry
from backend.patient.anthropometrics import SOURCE, estimate_segments
from backend.identification.models import Identification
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
           "update_patient", "set_assignments", "read_model", "timeline"]


class PatientNotFound(Exception):
    pass


class AssignmentError(ValueError):
    pass


_ASSIGNMENTS = (
    select(PatientAssignment.patient_id, PatientAssignment.kind, PatientAssignment.user_id)
    .where(PatientAssignment.patient_id.in_(bindparam("ids", expanding=True)))
    .order_by(PatientAssignment.user_id)
)


def _assignments(db: Session, patient_ids: list[int]) -> dict[int, dict[str, list[int]]]:
    """``{patient_id: {"therapist": [...], "viewer": [...]}}`` in one query (no N+1)."""
    found: dict[int, dict[str, list[int]]] = {pid: {"therapist": [], "viewer": []} for pid in patient_ids}
    if patient_ids:
        rows = db.execute(_ASSIGNMENTS, {"ids": patient_ids})
        for patient_id, kind, user_id in rows:
            found[patient_id][kind].append(user_id)
    return found


# One statement for "exists and is assigned to this user in this role".
_VISIBLE = select(Patient).where(
    Patient.id == bindparam("patient_id"),
    exists().where(
        PatientAssignment.patient_id == Patient.id,
        PatientAssignment.user_id == bindparam("user_id"),
        PatientAssignment.kind == bindparam("kind"),
    ),
)


def visible_patient(db: Session, *, user: User, patient_id: int, treat: bool = False) -> Patient:
    """The patient if ``user`` may see it (``treat``: may change it or run sessions).

    Raises
    ------
    PatientNotFound
        If it does not exist or ``user`` may not see (or treat) it.
    """
    if user.role == "admin":
        patient = db.get(Patient, patient_id)
    elif user.role in ("therapist", "viewer"):
        kind = "therapist" if (treat or user.role == "therapist") else "viewer"
        patient = db.scalar(_VISIBLE, {"patient_id": patient_id, "user_id": user.id, "kind": kind})
    else:
        patient = None
    if patient is None:
        raise PatientNotFound(patient_id)
    return patient


@functools.cache
def _list_statement(restricted: bool, search: bool):
    """The list query, built once per shape (building it cost more than running it)."""
    page = select(Patient.id)
    if restricted:
        page = page.join(PatientAssignment, PatientAssignment.patient_id == Patient.id).where(
            PatientAssignment.user_id == bindparam("user_id"), PatientAssignment.kind == bindparam("kind")
        )
    if search:
        page = page.where(Patient.name.ilike(bindparam("pattern")))
    page = page.order_by(Patient.name, Patient.id).limit(bindparam("limit")).subquery()
    therapist = aliased(PatientAssignment, name="therapist")
    return (
        select(Patient.id, Patient.name, Patient.birth_date, Patient.sex, Patient.updated_at, therapist.user_id)
        .join(page, page.c.id == Patient.id)
        .outerjoin(therapist, and_(therapist.patient_id == Patient.id, therapist.kind == "therapist"))
        .order_by(Patient.name, Patient.id, therapist.user_id)
    )


def list_patients(db: Session, *, user: User, query: str | None = None, limit: int = 200) -> list[PatientSummary]:
    """Summaries of the patients ``user`` may see, by name, in one statement.

    Columns, not ORM objects, and the therapists joined in rather than fetched
    with a second query: this is the busiest route, and loading whole rows (with
    their JSON columns) cost most of its time.
    """
    restricted = user.role != "admin"
    params: dict = {"limit": limit}
    if restricted:
        params.update(user_id=user.id, kind="therapist" if user.role == "therapist" else "viewer")
    if query:
        params["pattern"] = f"%{query}%"
    rows = db.execute(_list_statement(restricted, bool(query)), params)
    found: dict[int, dict] = {}
    for patient_id, name, birth_date, sex, updated_at, therapist_id in rows:
        item = found.get(patient_id)
        if item is None:
            item = found[patient_id] = dict(id=patient_id, name=name, birth_date=birth_date, sex=sex, therapist_ids=[], updated_at=updated_at)
        if therapist_id is not None:
            item["therapist_ids"].append(therapist_id)
    return [PatientSummary(**item) for item in found.values()]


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
    for row in db.scalars(select(Identification).where(Identification.patient_id == patient.id)):
        configs = ", ".join(row.configurations)
        items.append(
            TimelineItem(kind="identification", at=as_utc(row.created_at), title=f"Leg identification ({configs}): {row.status}",
                         identification_id=row.id)
        )
    changes = db.scalars(
        select(AuditEntry).where(AuditEntry.patient_id == patient.id, AuditEntry.action == "patient.limits.update")
    )
    for entry in changes:
        items.append(TimelineItem(kind="limits_changed", at=as_utc(entry.at), title=f"Limits changed by {entry.actor_username}"))
    return sorted(items, key=lambda item: item.at, reverse=True)

"""Write audit entries.  Entries name who, what, when (UTC) and from where, never
the values of personal data, passwords or tokens: only ids and action names."""

from __future__ import annotations

from sqlalchemy import insert
from sqlalchemy.orm import Session

from backend.audit.models import AuditEntry
from backend.timeutil import utcnow

__all__ = ["ACTIONS", "record"]

# Every action the log knows; tests check each leaves exactly one entry.
ACTIONS = (
    "login",
    "login.failed",
    "logout",
    "user.create",
    "user.update",
    "patient.list",
    "patient.read",
    "patient.create",
    "patient.update",
    "patient.anthropometrics.update",
    "patient.limits.update",
    "patient.assignments.update",
    "patient.timeline.read",
    "patient.progress.read",
    "patient.identification.create",
    "patient.identification.confirm_pose",
    "patient.identification.stop",
    "patient.identification.read",
    "patient.calibration.create",
    "patient.calibration.read",
    "patient.emg_reference.create",
    "patient.emg_reference.read",
    "session.start",
    "session.stop",
    "session.estop",
    "session.gains.update",
    "session.watch",
    "session.review",
    "session.export.csv",
    "session.export.mcap",
    "session.report.export",
    "device.rearm",
    "audit.search",
)


# On the table, not the ORM entity, and without fetching the new id back: the
# ORM's bulk-insert path and PostgreSQL's RETURNING were half of the cost of
# the audit write, which every read of a record pays.
_INSERT = insert(AuditEntry.__table__).inline()


def record(
    db: Session,
    *,
    action: str,
    actor=None,
    actor_username: str | None = None,
    target_type: str = "",
    target_id: str | int = "",
    patient_id: int | None = None,
    ip: str = "",
    outcome: str = "ok",
    commit: bool = True,
) -> None:
    """Append one entry (and commit, unless the caller commits it with its change).

    A Core INSERT on the session's connection, not an ORM object: this runs on
    every read of a record, and the unit of work's flush cost more than the
    statement itself."""
    if action not in ACTIONS:
        raise ValueError(f"unknown audit action {action!r}")
    values = dict(
        at=utcnow(),
        actor_id=getattr(actor, "id", None),
        actor_username=actor_username if actor_username is not None else getattr(actor, "username", ""),
        actor_role=getattr(actor, "role", ""),
        action=action,
        target_type=target_type,
        target_id=str(target_id),
        patient_id=patient_id,
        ip=ip[:64],
        outcome=outcome,
    )
    db.connection().execute(_INSERT, values)
    if commit:
        db.commit()

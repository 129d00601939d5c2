"""``GET /api/audit``: admins search the log.  There is no route that changes it."""

from __future__ import annotations

from datetime import datetime

from fastapi import APIRouter, Depends, Query, Request
from pydantic import BaseModel, ConfigDict
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.audit.models import AuditEntry
from backend.audit.service import record
from backend.ids import QueryId
from backend.auth.dependencies import client_ip, get_db, require_role
from backend.user.models import User

router = APIRouter(prefix="/api/audit", tags=["audit"])


class AuditRead(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    at: datetime
    actor_username: str
    actor_role: str
    action: str
    target_type: str
    target_id: str
    patient_id: int | None
    ip: str
    outcome: str


class AuditPage(BaseModel):
    total: int
    entries: list[AuditRead]


@router.get("", response_model=AuditPage)
def search_route(
    request: Request,
    actor: str | None = Query(default=None, max_length=64),
    action: str | None = Query(default=None, max_length=64),
    patient_id: QueryId = None,
    since: datetime | None = None,
    until: datetime | None = None,
    limit: int = Query(default=100, ge=1, le=1000),
    offset: int = Query(default=0, ge=0, le=10_000_000),
    db: Session = Depends(get_db),
    user: User = Depends(require_role("admin")),
) -> AuditPage:
    conditions = []
    if actor:
        conditions.append(AuditEntry.actor_username == actor)
    if action:
        conditions.append(AuditEntry.action == action)
    if patient_id is not None:
        conditions.append(AuditEntry.patient_id == patient_id)
    if since is not None:
        conditions.append(AuditEntry.at >= since)
    if until is not None:
        conditions.append(AuditEntry.at <= until)
    total = db.scalar(select(func.count()).select_from(AuditEntry).where(*conditions))
    rows = db.scalars(select(AuditEntry).where(*conditions).order_by(AuditEntry.id.desc()).limit(limit).offset(offset))
    page = AuditPage(total=total, entries=[AuditRead.model_validate(r) for r in rows])
    record(db, action="audit.search", actor=user, target_type="audit", ip=client_ip(request))
    return page

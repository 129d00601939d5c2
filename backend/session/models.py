"""The ``sessions`` table: every controller session, its patient and recording."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, Float, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from backend.database.core import Base
from backend.database.types import UTCDateTime
from backend.timeutil import utcnow

__all__ = ["SessionRecord"]


class SessionRecord(Base):
    __tablename__ = "sessions"

    id: Mapped[str] = mapped_column(String(36), primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    therapist_id: Mapped[int] = mapped_column(ForeignKey("users.id"), index=True)
    device_id: Mapped[str] = mapped_column(String(64))
    device_kind: Mapped[str] = mapped_column(String(16))
    mode: Mapped[str] = mapped_column(String(24))
    gains: Mapped[dict] = mapped_column(JSON)
    trajectory: Mapped[dict] = mapped_column(JSON)
    state: Mapped[str] = mapped_column(String(16))
    stop_reason: Mapped[str | None] = mapped_column(String(255), nullable=True)
    started_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    stopped_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    stats: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    recording_path: Mapped[str | None] = mapped_column(String(255), nullable=True)
    # The backend node that runs it (backend.node_id): several share one database.
    backend_node: Mapped[str | None] = mapped_column(String(64), nullable=True)
    recording_duration_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    # backend.review.clinical's summary, stored when the session ends (or on first read).
    clinical_summary: Mapped[dict | None] = mapped_column(JSON, nullable=True)

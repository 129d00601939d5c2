"""The ``emg_references`` table: a patient's reference contractions (MVC), one row per trial."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from backend.database.core import Base
from backend.database.types import UTCDateTime
from backend.timeutil import utcnow

__all__ = ["EmgReference"]


class EmgReference(Base):
    __tablename__ = "emg_references"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    created_by: Mapped[int] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    # When the reference became usable (done) or failed; sessions that start after a done
    # row's finished_at are normalised by it.
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    device_id: Mapped[str] = mapped_column(String(64))
    # The trial's own knee-exoskeleton session (mode "emg-reference"): its recording is the data.
    session_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    # "running", "done" or "failed"
    status: Mapped[str] = mapped_column(String(16), default="running")
    error: Mapped[str | None] = mapped_column(String(500), nullable=True)
    # Per muscle [V]: the best 500 ms window's mean envelope, and its RMS (backend.emg.mvc). None unless done.
    mvc_V: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    mvc_rms_V: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    # The trial's protocol and how the patient was asked, the windows' times, rest levels and contrasts.
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)

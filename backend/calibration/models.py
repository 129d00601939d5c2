"""The ``cable_calibrations`` table: a patient's tau_m calibrations on the cable robot, one row per run."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from backend.database.core import Base
from backend.database.types import UTCDateTime
from backend.timeutil import utcnow

__all__ = ["CableCalibration"]


class CableCalibration(Base):
    __tablename__ = "cable_calibrations"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    created_by: Mapped[int] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    device_id: Mapped[str] = mapped_column(String(64))
    # The manoeuvre's own session (mode "calibration"): its recording is the data.
    session_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    # "running", "done" or "failed"
    status: Mapped[str] = mapped_column(String(16), default="running")
    error: Mapped[str | None] = mapped_column(String(500), nullable=True)
    # How the simulated patient was asked to relax (the device's answer), for the record.
    relax: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    # InnateTorqueFit.to_dict(): what the sessions load (None unless done).
    fit: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    # CalibrationAnalysis.summary() and .series(): held-out error, plot series.
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)

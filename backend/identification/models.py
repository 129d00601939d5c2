"""The ``identifications`` table: a patient's leg-impedance fits, one row per visit."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from backend.database.core import Base
from backend.database.types import UTCDateTime
from backend.timeutil import utcnow

__all__ = ["Identification"]


class Identification(Base):
    __tablename__ = "identifications"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    created_by: Mapped[int] = mapped_column(ForeignKey("users.id"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    # "upload" (CSV records), "rig" (the simulated rig in the compute pool) or
    # "device" (seed 003's protocol on a pneumatic rig over Zenoh, one session per configuration)
    source: Mapped[str] = mapped_column(String(16))
    # "running", "done" or "failed"
    status: Mapped[str] = mapped_column(String(16), default="running")
    error: Mapped[str | None] = mapped_column(String(500), nullable=True)
    configurations: Mapped[list] = mapped_column(JSON)
    # IdentificationResult.to_dict(traces=True): parameters with std and flags,
    # fit quality per record, the equivalent foot impedance.
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    # A device run's sessions (mode "identification"), in order; None for the other sources.
    session_ids: Mapped[list | None] = mapped_column(JSON, nullable=True)
    # The backend node that runs it (backend.node_id): several share one database.
    backend_node: Mapped[str | None] = mapped_column(String(64), nullable=True)

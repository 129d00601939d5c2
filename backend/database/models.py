"""Every ORM model, imported in one place so Alembic sees the whole schema."""

from backend.audit.models import AuditEntry
from backend.auth.models import AuthSession, LoginFailure
from backend.calibration.models import CableCalibration
from backend.database.core import Base
from backend.emg.models import EmgReference
from backend.identification.models import Identification
from backend.patient.models import Patient, PatientAssignment
from backend.session.models import SessionRecord
from backend.user.models import User

__all__ = ["Base", "AuditEntry", "AuthSession", "LoginFailure", "Patient", "PatientAssignment", "SessionRecord", "User", "Identification", "CableCalibration", "EmgReference"]

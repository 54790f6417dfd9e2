"""Every table, so that Alembic and the drift test see the whole schema."""

from app.accounts.models import AccessToken, Clinician, SignInFailure
from app.audit.models import AuditEntry
from app.db import Base
from app.intake.models import Intake
from app.patients.models import Patient
from app.reports.models import ExportRecord
from app.sessions.models import SessionEvent, TherapySession

__all__ = [
    "AccessToken",
    "AuditEntry",
    "Base",
    "Clinician",
    "ExportRecord",
    "Intake",
    "Patient",
    "SessionEvent",
    "SignInFailure",
    "TherapySession",
]

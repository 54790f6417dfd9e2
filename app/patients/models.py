"""Patients: pseudonymous, a clinic code and an optional birth year, never a name."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import ForeignKey, Index, String, func
from sqlalchemy.orm import Mapped, mapped_column

from app.db import Base, UTCDateTime, utcnow


class Patient(Base):
    __tablename__ = "patient"

    id: Mapped[int] = mapped_column(primary_key=True)
    code: Mapped[str] = mapped_column(String(32), unique=True)
    birth_year: Mapped[int | None]
    clinician_id: Mapped[int] = mapped_column(ForeignKey("clinician.id"), index=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


# Codes that differ only in case are one patient on paper: the database refuses a second, so
# concurrent registrations cannot both pass the service's check (migration 0003).
Index("uq_patient_code_folded", func.lower(Patient.code), unique=True)

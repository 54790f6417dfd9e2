"""A personality intake: the instrument, the answers or scale scores, and the result."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, String
from sqlalchemy.orm import Mapped, mapped_column

from app.db import Base, UTCDateTime, utcnow


class Intake(Base):
    __tablename__ = "intake"

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patient.id"), index=True)
    clinician_id: Mapped[int] = mapped_column(ForeignKey("clinician.id"))
    instrument: Mapped[str] = mapped_column(String(64))
    version: Mapped[str] = mapped_column(String(32))
    answers: Mapped[list[int] | None] = mapped_column(JSON)
    scores: Mapped[dict[str, Any]] = mapped_column(JSON)
    extraversion: Mapped[float]
    threshold: Mapped[float]
    personality: Mapped[str] = mapped_column(String(16))
    flags: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)

"""The export record: who took which data out of (or brought it into) the server, and when."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, String
from sqlalchemy.orm import Mapped, mapped_column

from app.db import Base, UTCDateTime, utcnow


class ExportRecord(Base):
    """One export (a session report, a study export) or session import; never updated."""

    __tablename__ = "export_record"

    id: Mapped[int] = mapped_column(primary_key=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    # The signed-in clinician (API), or the clinician an import was made for (command line).
    clinician_id: Mapped[int | None] = mapped_column(
        ForeignKey("clinician.id", ondelete="SET NULL"), index=True
    )
    via: Mapped[str] = mapped_column(String(8))  # "api" or "cli"
    # The operating-system account that ran a command-line export or import.
    system_user: Mapped[str | None] = mapped_column(String(128))
    kind: Mapped[str] = mapped_column(String(32))  # "session report", "study export", ...
    format: Mapped[str] = mapped_column(String(16))
    session_ids: Mapped[list[int]] = mapped_column(JSON)
    patient_ids: Mapped[list[int]] = mapped_column(JSON)
    details: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)

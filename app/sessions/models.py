"""Adaptation sessions and their append-only event logs."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, ForeignKey, Index, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from app.db import Base, UTCDateTime, utcnow


class TherapySession(Base):
    """One patient visit. ``state`` caches the session machine; the event log is the truth."""

    __tablename__ = "therapy_session"
    # The list counts a clinician's sessions by status and archive from this index alone,
    # never reading the rows, whose engine state makes them large (app/sessions/listing.py).
    __table_args__ = (Index("ix_therapy_session_listed", "clinician_id", "status", "archived_at"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patient.id"), index=True)
    clinician_id: Mapped[int] = mapped_column(ForeignKey("clinician.id"), index=True)
    intake_id: Mapped[int] = mapped_column(ForeignKey("intake.id"))
    protocol: Mapped[str] = mapped_column(String(64))
    learner: Mapped[str] = mapped_column(String(32))
    clock: Mapped[str] = mapped_column(String(16))
    personality: Mapped[str] = mapped_column(String(16))
    settings: Mapped[dict[str, Any]] = mapped_column(JSON)
    status: Mapped[str] = mapped_column(String(16), index=True)
    seed: Mapped[int]
    state: Mapped[dict[str, Any]] = mapped_column(JSON)
    last_seq: Mapped[int] = mapped_column(default=0)
    exercise_total: Mapped[int] = mapped_column(default=0)
    # None once the clinician revokes it (app/sessions/tokens.py).
    scale_token_hash: Mapped[str | None] = mapped_column(String(64), unique=True)
    robot_token_hash: Mapped[str | None] = mapped_column(String(64), unique=True)
    # Only sessions of a protocol scored by motion capture have one (Mitsunaga 2008).
    mocap_token_hash: Mapped[str | None] = mapped_column(String(64), unique=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, index=True)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    # The summary the list shows, kept by the service beside the state (app/sessions/summary.py).
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    ended_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    windows_closed: Mapped[int] = mapped_column(default=0)
    active_seconds: Mapped[float] = mapped_column(default=0.0)
    behaviour: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    # When a running live session's window closes: the ticker visits only those now due.
    window_ends_at: Mapped[datetime | None] = mapped_column(UTCDateTime, index=True)
    # The clinic's bookkeeping, not the session's story: neither is a log entry.
    archived_at: Mapped[datetime | None] = mapped_column(UTCDateTime)  # hidden from the list
    robot_seen_at: Mapped[datetime | None] = mapped_column(UTCDateTime)  # its last robot-status
    scale_seen_at: Mapped[datetime | None] = mapped_column(UTCDateTime)  # last health/exercises
    mocap_seen_at: Mapped[datetime | None] = mapped_column(UTCDateTime)  # its last health/frames


class SessionEvent(Base):
    """One entry of a session's log, numbered from 1; never updated or deleted."""

    __tablename__ = "session_event"
    __table_args__ = (
        UniqueConstraint("session_id", "seq"),
        UniqueConstraint("session_id", "idempotency_key"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(
        ForeignKey("therapy_session.id", ondelete="CASCADE"), index=True
    )
    seq: Mapped[int]
    type: Mapped[str] = mapped_column(String(32))
    at: Mapped[datetime] = mapped_column(UTCDateTime)
    recorded_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    data: Mapped[dict[str, Any]] = mapped_column(JSON)
    idempotency_key: Mapped[str | None] = mapped_column(String(128))
    body_hash: Mapped[str | None] = mapped_column(String(64))

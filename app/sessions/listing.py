"""The list of sessions as a paged summary, read from the session rows alone.

Its time does not grow with history: no log is replayed and no machine rebuilt; the rows'
summary columns (app/sessions/summary.py) hold what it shows.
"""

from __future__ import annotations

import base64
import binascii
import json
from dataclasses import dataclass
from datetime import UTC, date, datetime, time, timedelta
from typing import Any

from sqlalchemy import func, or_, select
from sqlalchemy.orm import Session, defer

from app.accounts.models import Clinician
from app.adaptation.protocols import get_protocol
from app.errors import Invalid
from app.patients.models import Patient
from app.sessions.machine import ENDED, STATUSES
from app.sessions.models import TherapySession

ARCHIVED = ("false", "true", "all")
IN_PROGRESS = ("running", "paused")


@dataclass(frozen=True)
class Filters:
    """What the list is narrowed to; every field optional."""

    patient_id: int | None = None
    statuses: tuple[str, ...] = ()
    created_from: date | None = None
    created_to: date | None = None
    q: str | None = None
    archived: str = "false"  # the clinic's working list: archived sessions hidden


def _start_of(day: date) -> datetime:
    return datetime.combine(day, time(), UTC)


def encode_cursor(last_id: int) -> str:
    return base64.urlsafe_b64encode(json.dumps({"before": last_id}).encode()).decode()


def decode_cursor(cursor: str) -> int:
    try:
        before = json.loads(base64.urlsafe_b64decode(cursor.encode()))["before"]
    except (ValueError, KeyError, TypeError, binascii.Error):
        raise Invalid("cursor is not one this list gave: pass next_cursor as it came") from None
    if not isinstance(before, int):
        raise Invalid("cursor is not one this list gave: pass next_cursor as it came")
    return before


def _where(clinician: Clinician, filters: Filters) -> list[Any]:
    conditions: list[Any] = []
    if not clinician.is_admin:
        conditions.append(TherapySession.clinician_id == clinician.id)
    if filters.patient_id is not None:
        conditions.append(TherapySession.patient_id == filters.patient_id)
    if filters.statuses:
        unknown = sorted(set(filters.statuses) - set(STATUSES))
        if unknown:
            raise Invalid(f"status must be one of {', '.join(STATUSES)}, not {unknown[0]!r}")
        conditions.append(TherapySession.status.in_(filters.statuses))
    if filters.created_from and filters.created_to and filters.created_from > filters.created_to:
        raise Invalid("created_from is after created_to")
    if filters.created_from is not None:
        conditions.append(TherapySession.created_at >= _start_of(filters.created_from))
    if filters.created_to is not None:  # the whole of that day
        conditions.append(
            TherapySession.created_at < _start_of(filters.created_to + timedelta(days=1))
        )
    if filters.archived not in ARCHIVED:
        raise Invalid(f"archived must be one of {', '.join(ARCHIVED)}, not {filters.archived!r}")
    if filters.archived == "false":
        # A session in progress is never hidden: one archived before it started shows again.
        conditions.append(
            or_(TherapySession.archived_at.is_(None), TherapySession.status.in_(IN_PROGRESS))
        )
    elif filters.archived == "true":
        conditions.append(TherapySession.archived_at.is_not(None))
    if filters.q:
        escaped = filters.q.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
        # The patients first: their table is small beside a year of sessions, and the
        # sessions are then found by the patient index, not by reading every row's code.
        matching = select(Patient.id).where(Patient.code.ilike(f"%{escaped}%", escape="\\"))
        conditions.append(TherapySession.patient_id.in_(matching))
    return conditions


def _item(session: TherapySession, patient_code: str) -> dict[str, Any]:
    behaviour = None
    if session.behaviour is not None:
        space = get_protocol(session.protocol).space(session.personality)
        behaviour = space.describe(tuple(session.behaviour[name] for name in space.names))
    return {
        "id": session.id,
        "patient_id": session.patient_id,
        "patient_code": patient_code,
        "clinician_id": session.clinician_id,
        "protocol": session.protocol,
        "learner": session.learner,
        "clock": session.clock,
        "personality": session.personality,
        "status": session.status,
        "ended": session.status in ENDED,
        "created_at": session.created_at,
        "started_at": session.started_at,
        "ended_at": session.ended_at,
        "updated_at": session.updated_at,
        "session_seconds": float(session.settings["session_minutes"]) * 60.0,
        "exercise_total": session.exercise_total,
        "windows_closed": session.windows_closed,
        "active_seconds": session.active_seconds,
        "behaviour": behaviour,
        "last_seq": session.last_seq,
        "archived": session.archived_at is not None,
        "archived_at": session.archived_at,
    }


def session_page(
    db: Session, *, clinician: Clinician, filters: Filters, limit: int, cursor: str | None
) -> dict[str, Any]:
    """One page of the sessions the clinician sees, newest first, and how many there are."""
    conditions = _where(clinician, filters)
    joined = select(TherapySession, Patient.code).join(
        Patient, Patient.id == TherapySession.patient_id
    )
    # The state (the engine snapshot, the largest column) is not needed for a summary.
    page = joined.where(*conditions).options(defer(TherapySession.state))
    if cursor is not None:
        page = page.where(TherapySession.id < decode_cursor(cursor))
    # One row more than asked says whether there is a next page.
    rows = db.execute(page.order_by(TherapySession.id.desc()).limit(limit + 1)).all()
    total = db.scalar(select(func.count()).select_from(TherapySession).where(*conditions))
    more = len(rows) > limit
    rows = rows[:limit]
    return {
        "items": [_item(session, code) for session, code in rows],
        "next_cursor": encode_cursor(rows[-1][0].id) if more else None,
        "total": total,
    }

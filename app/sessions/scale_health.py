"""The scale bridge's health reports: each says the scale is there, the log keeps the news.

The bridge reports every few seconds. Every report sets when the scale was last heard (a
column of the session's row, as exercise posts do); the log keeps a ``scale_health`` entry
when the health differs from the last one kept, or every 30 s while it does not.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy.orm import Session

from app.sessions import robot_status, service
from app.sessions.models import TherapySession
from app.sessions.schemas import ScaleHealthIn

# The health itself. The readings (last_reading_grams, seconds_since_reading) move with every
# pencil, every tremor of the balance and every second: restated with the health every 30 s.
HEALTH = ("status", "problems", "spool", "held")


def _health(data: dict[str, Any]) -> dict[str, Any]:
    return {key: data.get(key) for key in HEALTH}


def report(db: Session, *, session: TherapySession, body: ScaleHealthIn, now: datetime) -> bool:
    """Take the bridge's report on a locked session; returns whether the log took an entry."""
    session.scale_seen_at = now
    health = body.model_dump()
    if not robot_status.is_news(db, session.id, "scale_health", health, now, key=_health):
        return False
    # Logged at the session's clock (or now before the start), as service.act places it.
    service.act(db, session=session, action="scale_health", now=now, data=health)
    return True

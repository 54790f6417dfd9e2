"""A device bridge's health reports (the scale's, motion capture's): each says the device is there.

A bridge reports every few seconds. Every report sets when the device was last heard (a
column of the session's row, ``<device>_seen_at``, as its event posts do); the log keeps a
``<device>_health`` entry when the health differs from the last one kept, or every 30 s
while it does not.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel
from sqlalchemy.orm import Session

from app.sessions import robot_status, service
from app.sessions.models import TherapySession

Bridge = Literal["scale", "mocap"]

# The health itself. The rest (the last reading, seconds since a frame, frames read) moves with
# every pencil, every tremor of the balance and every frame: restated with the health every 30 s.
HEALTH = ("status", "problems", "spool", "held")


def _health(data: dict[str, Any]) -> dict[str, Any]:
    return {key: data.get(key) for key in HEALTH}


def report(
    db: Session, *, session: TherapySession, device: Bridge, body: BaseModel, now: datetime
) -> bool:
    """Take a bridge's report on a locked session; returns whether the log took an entry."""
    health = body.model_dump()
    type = f"{device}_health"
    if not robot_status.is_news(db, session.id, type, health, now, key=_health):
        service.heard(db, session, device, now)
        return False
    # Logged at the session's clock (or now before the start), as service.act places it;
    # append_log writes the time heard with the row.
    setattr(session, f"{device}_seen_at", now)
    service.act(db, session=session, action=type, now=now, data=health)
    return True

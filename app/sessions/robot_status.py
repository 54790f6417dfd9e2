"""The robot's word on itself, and whether a session's robot and scale are ready.

The robot reports the command version it performs and its own health every few seconds.
Every report sets when the robot was last heard (a column of the session's row); the log
keeps a ``robot_status`` entry only when a report says something new, or every 30 s while
nothing changes, so that heartbeats do not fill the log. The scale's health reports follow
the same rule (app/sessions/device_health.py). Readiness is read, never logged: a device
nothing was heard from for 15 s of server time is "missing".
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import bindparam, select
from sqlalchemy.orm import Session

from app.adaptation.protocols import get_protocol
from app.errors import Invalid
from app.sessions import machines, service
from app.sessions.entry_types import ENTRY_TYPES
from app.sessions.models import SessionEvent, TherapySession
from app.sessions.schemas import RobotStatusIn

SILENCE = timedelta(seconds=15)  # a device not heard for longer is missing
RESTATED = timedelta(seconds=30)  # an unchanged device report is logged at most this often


# The newest entry of a type, as a report compares with it: two columns, read with Core on
# the transaction's connection (no ORM object to load, no flush first).
_LATEST = (
    select(SessionEvent.data, SessionEvent.recorded_at)
    .where(
        SessionEvent.session_id == bindparam("session_id"), SessionEvent.type == bindparam("type")
    )
    .order_by(SessionEvent.seq.desc())
    .limit(1)
)


def is_news(
    db: Session,
    session_id: int,
    type: str,
    data: dict[str, Any],
    now: datetime,
    *,
    key: Callable[[dict[str, Any]], Any] = lambda data: data,
) -> bool:
    """Whether a device's report earns a log entry: it says something other than the last one
    kept (compared by ``key``), or that one is ``RESTATED`` old."""
    latest = db.connection().execute(_LATEST, {"session_id": session_id, "type": type}).first()
    return latest is None or key(latest.data) != key(data) or now - latest.recorded_at >= RESTATED


def report(db: Session, *, session: TherapySession, body: RobotStatusIn, now: datetime) -> bool:
    """Take the robot's report on a locked session; returns whether the log took an entry."""
    if session.clock == "live" and body.at is not None:
        raise Invalid("a live session follows the server's clock; leave out 'at'")
    # The kept machine's version, not the stored state's: the row is locked without it.
    machine = service.machine_to_change(session)
    current = machine.behaviour_version
    if body.command_version > current:
        raise Invalid(
            f"command_version {body.command_version} is ahead of the session's command "
            f"(version {current}): report the version robot-command gave"
        )
    data = body.model_dump(exclude={"at"})
    if not is_news(db, session.id, "robot_status", data, now):
        service.heard(db, session, "robot", now)
        machines.keep(session, machine)  # unchanged, as the row stores it
        return False
    # A simulated session: the robot's time, else the session's clock (none before the start).
    when = now if session.clock == "live" else body.at or machine.clock_time() or now
    entries = ENTRY_TYPES["robot_status"].apply(machine, when, data)
    service.append_entries(db, session, machine, entries, now=now, heard="robot")
    return True


def latest_of(events: Sequence[SessionEvent], type: str) -> SessionEvent | None:
    """The newest of ``events`` of this type."""
    return next((e for e in reversed(events) if e.type == type), None)


def _heard(seen: datetime | None, now: datetime) -> bool:
    return seen is not None and now - seen <= SILENCE


def _robot(
    session: TherapySession, events: Sequence[SessionEvent], now: datetime, behaviour_version: int
) -> dict[str, Any]:
    latest = latest_of(events, "robot_status")
    # Heard by this server, per its row: an imported log has reports but no robot here.
    seen = session.robot_seen_at
    said = {"command_version": None, "detail": None} if latest is None else latest.data
    if latest is None or not _heard(seen, now):
        state = "missing"
    elif not said["healthy"]:
        state = "unhealthy"
    elif said["command_version"] < behaviour_version:
        state = "behind"
    else:
        state = "ready"
    return {
        "state": state,
        "last_seen": seen,
        "command_version": said["command_version"],
        "detail": said["detail"],
    }


def _bridge(
    session: TherapySession, events: Sequence[SessionEvent], now: datetime, device: str
) -> dict[str, Any]:
    """A bridge's readiness (the scale's, motion capture's) from its last health and post."""
    health = latest_of(events, f"{device}_health")
    seen = getattr(session, f"{device}_seen_at")  # every health and event post, logged or not
    detail = None if health is None else "; ".join(health.data.get("problems") or ()) or None
    if not _heard(seen, now):
        state = "missing"
    elif health is not None and health.data["status"] == "error":
        state = "unhealthy"  # it cannot count (no port, a silent capture); warnings still count
    else:
        state = "ready"
    return {"state": state, "last_seen": seen, "detail": detail}


def devices(
    session: TherapySession,
    events: Sequence[SessionEvent],
    *,
    now: datetime,
    behaviour_version: int,
) -> dict[str, Any]:
    """Whether the session's robot, scale (and motion capture) are ready, at ``now``; the
    robot is behind if it performs a command older than ``behaviour_version``."""
    ready = {
        "robot": _robot(session, events, now, behaviour_version),
        "scale": _bridge(session, events, now, "scale"),
    }
    if get_protocol(session.protocol).reward == "pose":
        ready["mocap"] = _bridge(session, events, now, "mocap")
    return {**ready, "checked_at": now}

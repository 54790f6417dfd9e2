"""Held events: exercises the server would not count, kept until a clinician accepts or discards.

A scale bridge whose events are refused (stamped ahead of the server's clock, before the
start, while paused...) keeps them in its spool and reports them here; each is logged once
as ``exercise_held``. A clinician sees them on the dashboard and accepts one (it is counted
now, in the window running, under its own idempotency key, so the bridge's copy comes back a
duplicate) or discards it; either way a ``held_resolved`` entry says who decided, and the
bridge learns the outcome the next time it reports. Nothing here is ever deleted.

After the end a held event can still be decided: discarded, or counted as a late correction
(``exercise_counted_late``), which adds to the session's total but to no window and not to
the learner, whose windows were scored without it (docs/server.md, "Held events").

Motion capture's held frames (``pose_held``: a batch of frames refused for their time, late or
ahead of the server's clock) go the same way, with one difference: a clinician can only
discard them. A behaviour is scored from the frames captured during it and closes 2 s after
its end (docs/mitsunaga.md, "Timing"); by the time anyone decides, it has closed, and moving
its frames into the running behaviour would score one behaviour with another's body signals.
Keeping them held says which behaviours were scored on part of their frames, and why.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.errors import Conflict, NotFound
from app.sessions.entry_types import ENTRY_TYPES, HELD
from app.sessions.models import SessionEvent, TherapySession
from app.sessions.schemas import ExerciseEventIn
from app.sessions.service import append_entries, exercise_body_hash, machine_of

RESOLUTIONS = ("accepted", "discarded")
KINDS = {"exercise_held": "exercise", "pose_held": "pose"}


def _log(db: Session, session_id: int) -> list[SessionEvent]:
    query = (
        select(SessionEvent)
        .where(SessionEvent.session_id == session_id, SessionEvent.type.in_(HELD))
        .order_by(SessionEvent.seq)
    )
    return list(db.scalars(query))


def held_events(db: Session, *, session: TherapySession) -> list[dict[str, Any]]:
    """Every event reported held in this session, oldest first, with what became of it."""
    held: dict[str, dict[str, Any]] = {}
    for entry in _log(db, session.id):
        data = entry.data
        if entry.type in KINDS and data["id"] not in held:
            held[data["id"]] = {
                **data,
                "kind": KINDS[entry.type],
                "held_at": entry.recorded_at,
                "status": "held",
            }
        elif entry.type == "held_resolved" and data["id"] in held:
            held[data["id"]].update(
                status=data["resolution"], resolved_by=data["by"], resolved_at=entry.recorded_at
            )
        elif entry.type == "exercise_counted_late" and data["id"] in held:
            held[data["id"]]["counted_after_end"] = True
    return list(held.values())


def _when(session: TherapySession, now: datetime) -> datetime:
    """A record's time: the server's for live sessions, the session's clock for simulated."""
    if session.clock == "live":
        return now
    return machine_of(session).clock_time() or now


def _record(db: Session, session: TherapySession, type: str, data: dict, now: datetime) -> None:
    machine = machine_of(session)
    entries = ENTRY_TYPES[type].apply(machine, _when(session, now), data)
    append_entries(db, session, machine, entries, now=now)


def report_held(
    db: Session,
    *,
    session: TherapySession,
    events: list[dict[str, Any]],
    now: datetime,
    type: str = "exercise_held",
) -> list[dict[str, str]]:
    """A bridge's held events (or frames): log the new ones; answer what became of each."""
    known = {e["id"]: e for e in held_events(db, session=session)}
    rows = db.execute(
        select(SessionEvent.idempotency_key, SessionEvent.body_hash).where(
            SessionEvent.session_id == session.id,
            SessionEvent.idempotency_key.in_([e["id"] for e in events]),
        )
    )
    counted = {key: digest for key, digest in rows}
    results = []
    for event in events:
        key = event["id"]
        if key in known:
            results.append({"id": key, "status": known[key]["status"]})
            continue
        if type == "exercise_held" and counted.get(key) == _digest(event):
            # Counted after all (a resend got through): nothing is held.
            results.append({"id": key, "status": "accepted"})
            continue
        _record(db, session, type, event, now)
        known[key] = {**event, "status": "held"}
        results.append({"id": key, "status": "held"})
    return results


def resolve_held(
    db: Session,
    *,
    session: TherapySession,
    event_id: str,
    resolution: str,
    clinician: Clinician,
    now: datetime,
) -> dict[str, Any]:
    """Accept a held event (count it now) or discard it; each held event is decided once."""
    held = {e["id"]: e for e in held_events(db, session=session)}
    event = held.get(event_id)
    if event is None:
        raise NotFound(f"session {session.id} holds no event {event_id!r}")
    if event["status"] != "held":
        raise Conflict(f"event {event_id!r} was already {event['status']}")
    if resolution == "accepted" and event["kind"] == "pose":
        raise Conflict(
            "frames count only for the behaviour they were captured in, which has closed: "
            "discard them (the log keeps that they were refused, and why)"
        )
    resolved = {"id": event_id, "resolution": resolution, "by": clinician.username}
    if resolution == "accepted":
        _count(db, session, event, clinician, now)
    _record(db, session, "held_resolved", resolved, now)
    return next(e for e in held_events(db, session=session) if e["id"] == event_id)


def _body(event: dict[str, Any]) -> ExerciseEventIn:
    """The event as the bridge posted it (its body hash identifies it)."""
    return ExerciseEventIn.model_validate(
        {k: event[k] for k in ("id", "occurred_at", "count", "weight_grams")}
    )


def _digest(event: dict[str, Any]) -> str:
    return exercise_body_hash(_body(event))


def _count(
    db: Session,
    session: TherapySession,
    event: dict[str, Any],
    clinician: Clinician,
    now: datetime,
) -> None:
    """Count a held event in the window running now; its best-known time stays in the log."""
    body = _body(event)
    digest = exercise_body_hash(body)
    taken = db.scalar(
        select(SessionEvent.body_hash).where(
            SessionEvent.session_id == session.id, SessionEvent.idempotency_key == body.id
        )
    )
    if taken == digest:
        return  # the bridge's resend got through meanwhile: counted once already
    if taken is not None:
        raise Conflict(
            f"another event is already counted under id {body.id!r}: discard this one instead"
        )
    machine = machine_of(session)
    if machine.ended:
        _count_late(db, session, event, body, clinician, now)
        return
    if machine.status == "created":
        raise Conflict("cannot count it: the session is created (not started yet)")
    if machine.status == "paused":
        raise Conflict("the session is paused: resume it, then accept the event")
    # Like a late event from a spool: closed windows stay closed, it counts in the running one.
    occurred = datetime.fromisoformat(event.get("estimated_at") or event["occurred_at"])
    ceiling = now if session.clock == "live" else machine.clock_time() or now
    at = max(min(occurred, ceiling), machine.clock_time() or now)
    entries, counted = machine.exercise(at, body.count, body.weight_grams, occurred.isoformat())
    if not counted:
        raise Conflict(f"not counted: the session is {machine.status}")
    append_entries(db, session, machine, entries, now=now, key=body.id, body_hash=digest)


def _count_late(
    db: Session,
    session: TherapySession,
    event: dict[str, Any],
    body: ExerciseEventIn,
    clinician: Clinician,
    now: datetime,
) -> None:
    """Count a held event in an ended session's total, under its own key, as a correction."""
    machine = machine_of(session)
    data = {
        "id": body.id,
        "count": body.count,
        "weight_grams": body.weight_grams,
        "occurred_at": event.get("estimated_at") or event["occurred_at"],
        "by": clinician.username,
    }
    entries = ENTRY_TYPES["exercise_counted_late"].apply(machine, _when(session, now), data)
    digest = exercise_body_hash(body)
    append_entries(db, session, machine, entries, now=now, key=body.id, body_hash=digest)

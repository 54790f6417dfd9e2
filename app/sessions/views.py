"""Read models of a session: its summary, the robot's command, its timeline."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.adaptation.protocols import get_protocol
from app.sessions import machines, robot_status
from app.sessions.entry_types import ENDINGS
from app.sessions.machine import SessionMachine
from app.sessions.models import SessionEvent, TherapySession
from app.sessions.prior import prior_of
from app.sessions.service import machine_of
from app.sessions.timeline import timeline


def _elapsed(session: TherapySession, machine: SessionMachine, now: datetime) -> float:
    return machine.elapsed(now.timestamp() if session.clock == "live" else None)


def _time(seconds: float | None) -> datetime | None:
    return None if seconds is None else datetime.fromtimestamp(seconds, UTC)


def robot_command(session: TherapySession) -> dict[str, Any]:
    """What the robot should be doing now, with the lines to say."""
    machine = machine_of(session)
    protocol = get_protocol(session.protocol)
    behaviour = machine.current_behaviour()
    interaction = (
        None if protocol.schedule is None else protocol.schedule(session.seed, machine.window_index)
    )
    return {
        "session_id": session.id,
        "status": session.status,
        "ended": machine.ended,
        "version": machine.behaviour_version,
        "protocol": session.protocol,
        "personality": session.personality,
        "parameters": machine.engine.space.describe(behaviour),
        "script": list(protocol.script_lines(session.personality, behaviour))
        if interaction is None
        else interaction["lines"],
        "interaction": interaction,
        "trial": machine.current_trial(),
        "adapting": machine.engine.adapting,
    }


def _read(db: Session, session: TherapySession) -> list[SessionEvent]:
    """The log without its motion-capture points: no read model uses them, and they are
    most of a motion-capture session's log (a batch a second)."""
    query = (
        select(SessionEvent)
        .where(SessionEvent.session_id == session.id, SessionEvent.type != "pose_sampled")
        .order_by(SessionEvent.seq)
    )
    return list(db.scalars(query))


def session_read(db: Session, session: TherapySession, *, now: datetime) -> dict[str, Any]:
    machine = machines.stored(session) or machine_of(session)
    engine = machine.engine
    events = _read(db, session)
    elapsed = _elapsed(session, machine, now)
    window = None
    if session.status in ("running", "paused"):
        start, end = machine.window_bounds(machine.window_index)
        window = {
            "index": machine.window_index,
            "start": start,
            "end": end,
            "exercises": machine.window_exercises,
            "ends_at": machine.window_end_at(),
        }
    return {
        "id": session.id,
        "patient_id": session.patient_id,
        "clinician_id": session.clinician_id,
        "protocol": session.protocol,
        "learner": session.learner,
        "clock": session.clock,
        "personality": session.personality,
        "status": session.status,
        "ended": machine.ended,
        "end_reason": _end_reason(events),
        "settings": session.settings,
        "created_at": session.created_at,
        "started_at": _time(machine.started),
        "clock_time": _time(machine.clock),
        "active_seconds": elapsed,
        "session_seconds": machine.session_seconds,
        "exercise_total": session.exercise_total,
        "behaviour": engine.space.describe(machine.current_behaviour()),
        "behaviour_version": machine.behaviour_version,
        "trial": machine.current_trial(),
        "adapting": engine.adapting,
        "gate_message": engine.gate_message(),
        "control": machine.control,
        "window": window,
        "learner_summary": engine.learner.summary(),
        "windows": timeline(engine.space, events, elapsed)["windows"],
        "last_seq": session.last_seq,
        "scale_health": _latest(events, "scale_health"),
        "mocap_health": _latest(events, "mocap_health"),
        "survey": _latest(events, "survey"),
        "prior": prior_of(session.settings),
        "devices": robot_status.devices(
            session, events, now=now, behaviour_version=machine.behaviour_version
        ),
        "archived": session.archived_at is not None,
        "archived_at": session.archived_at,
    }


def _latest(events: list[SessionEvent], type: str) -> dict[str, Any] | None:
    event = robot_status.latest_of(events, type)
    return None if event is None else {**event.data, "at": event.at}


def _end_reason(events: list[SessionEvent]) -> str | None:
    # The first ending counts: a stop logged as the length is reached ends nothing more.
    ending = next((e for e in events if e.type in ENDINGS), None)
    return None if ending is None else ending.data.get("reason")


def session_timeline(db: Session, session: TherapySession, *, now: datetime) -> dict[str, Any]:
    machine = machine_of(session)
    events = _read(db, session)
    return {
        "session_id": session.id,
        "status": session.status,
        "session_seconds": machine.session_seconds,
        "survey": _latest(events, "survey"),
        **timeline(machine.engine.space, events, _elapsed(session, machine, now)),
    }

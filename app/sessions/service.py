"""Sessions: create them, feed them events, read them back. Services never commit."""

from __future__ import annotations

import hashlib
import hmac
import json
import secrets
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import JSON, bindparam, column, func, insert, literal, select, update
from sqlalchemy.orm import Session, defer, sessionmaker
from sqlalchemy.orm.attributes import instance_state, set_committed_value

from app.accounts.models import Clinician
from app.accounts.service import new_token, token_hash
from app.adaptation.learners import learner_class, session_option_learners, unsupported_reason
from app.adaptation.protocols import get_protocol
from app.db import UTCDateTime, reader, utcnow
from app.errors import Conflict, Forbidden, Invalid, NotFound, Unauthorized
from app.intake.models import Intake
from app.intake.service import latest_intake
from app.patients.models import Patient
from app.patients.service import get_patient
from app.sessions import machines, summary
from app.sessions.entry_types import ACTIONS, replay
from app.sessions.machine import (
    ENDED,
    Entry,
    SessionMachine,
    SessionStateError,
    TimeWentBackwards,
    machine_for,
)
from app.sessions.models import SessionEvent, TherapySession
from app.sessions.notify import CHANNEL, announce
from app.sessions.prior import choose_prior
from app.sessions.schemas import ExerciseEventIn, SessionCreate, SurveyIn
from app.sessions.survey_intervals import survey_intervals
from app.settings import Settings


@dataclass(frozen=True)
class CreatedSession:
    session: TherapySession
    scale_token: str
    robot_token: str
    mocap_token: str | None = None


def _as_entry(event: SessionEvent) -> Entry:
    return Entry(event.type, event.at, event.data)


def as_json(data: Any) -> Any:
    """Data as the database gives it back (JSON), for comparing entries."""
    return json.loads(json.dumps(data))


# --- creating and finding ---------------------------------------------------------------


def create_session(
    db: Session, *, clinician: Clinician, data: SessionCreate, now: datetime
) -> CreatedSession:
    """A new session for one of the clinician's patients, with its two device tokens."""
    patient = get_patient(db, clinician=clinician, patient_id=data.patient_id)
    intake = latest_intake(db, patient_id=patient.id)
    if intake is None:
        raise Conflict(
            f"patient {patient.code} has no personality intake yet; record one before "
            "starting a session, it picks the robot's parameter set"
        )
    protocol = get_protocol(data.protocol)
    learner = learner_class(data.learner)
    if data.learner == "oracle":
        raise Invalid("learner 'oracle' needs a simulated patient's preference; pick another")
    unsupported = unsupported_reason(
        data.learner, protocol.space(intake.personality), protocol.name
    )
    if unsupported:
        raise Invalid(unsupported)
    # What the settings leave out, the protocol decides (Mitsunaga's: 10 s behaviours, no gate).
    settings = data.settings.model_copy(
        update={
            "session_minutes": data.settings.session_minutes or protocol.session_minutes,
            "window_seconds": data.settings.window_seconds or protocol.window_seconds,
            "gate": data.settings.gate or protocol.gate,
        }
    )
    options: dict[str, Any] = dict(protocol.learner_defaults.get(data.learner, {}))
    # The options each learner lets a session set (its session_options).
    for option, takers in session_option_learners().items():
        value = getattr(settings, option)
        if value is None:
            continue
        if data.learner not in takers:
            named = " or ".join(map(repr, takers))
            raise Invalid(f"settings.{option} applies to learner {named} only")
        options[option] = value
    space = protocol.space(intake.personality)
    if settings.start is not None:
        options["start"] = list(space.check(settings.start))
    prior_options, prior = choose_prior(
        db,
        patient_id=patient.id,
        protocol=protocol.name,
        personality=intake.personality,
        learner=data.learner,
        space=space,
        requested=settings.prior,
    )
    options = {**prior_options, **options}  # a start given by hand wins
    seed = settings.seed if settings.seed is not None else secrets.randbelow(2**31)
    created = {
        "protocol": protocol.name,
        "personality": intake.personality,
        "learner": data.learner,
        # Replays use this version of the learner, whatever the current one is by then.
        "learner_version": learner.version,
        "learner_options": options,
        "seed": seed,
        "clock": data.clock,
        "intake_id": intake.id,
        "patient_id": patient.id,
        "settings": {
            **settings.model_dump(exclude={"seed", "start"}),
            "prior": prior,
            "seed": seed,
            "start": None if settings.start is None else space.as_dict(space.check(settings.start)),
        },
    }
    machine = machine_for(created)
    opened = open_session(
        db, patient=patient, intake=intake, machine=machine, created=created, now=now
    )
    append_entries(db, opened.session, machine, [Entry("created", now, created, True)], now=now)
    return opened


def open_session(
    db: Session,
    *,
    patient: Patient,
    intake: Intake,
    machine: SessionMachine,
    created: dict[str, Any],
    now: datetime,
) -> CreatedSession:
    """A session's row with new device tokens for the log ``created`` begins, still empty
    (append_log fills it)."""
    scale_token, robot_token = new_token(), new_token()
    mocap_token = new_token() if machine.scored_by_pose else None
    session = TherapySession(
        patient_id=patient.id,
        clinician_id=patient.clinician_id,  # an admin's session belongs to the patient's clinician
        intake_id=intake.id,
        protocol=machine.protocol,
        learner=machine.engine.learner.name,
        clock=created["clock"],
        personality=machine.personality,
        settings=created["settings"],
        status=machine.status,
        seed=created["seed"],
        state=machine.to_json(),
        last_seq=0,
        exercise_total=0,
        scale_token_hash=token_hash(scale_token),
        robot_token_hash=token_hash(robot_token),
        mocap_token_hash=None if mocap_token is None else token_hash(mocap_token),
        created_at=now,
        updated_at=now,
    )
    db.add(session)
    db.flush()
    return CreatedSession(session, scale_token, robot_token, mocap_token)


# The hot paths' statements are built once: building one costs more than running it.
_BY_ID = select(TherapySession).where(TherapySession.id == bindparam("session_id"))
# A session looked up to change comes without its state, the row's largest column: a kept
# machine whose row has not moved on is the state (machines.py), and only a rebuild reads
# it, in the same transaction, from the row this one holds.
_TO_CHANGE = _BY_ID.options(defer(TherapySession.state))
# Rows are locked for the whole transaction on PostgreSQL; SQLite's writers are already
# serialised by BEGIN IMMEDIATE (app/db.py).
_BY_ID_LOCKED = _TO_CHANGE.with_for_update()
_BY_ID_UNLESS_LOCKED = _TO_CHANGE.with_for_update(skip_locked=True)
_RECEIVED = select(SessionEvent.idempotency_key, SessionEvent.body_hash).where(
    SessionEvent.session_id == bindparam("session_id"),
    SessionEvent.idempotency_key.in_(bindparam("keys", expanding=True)),
)


def _row(db: Session, session_id: int, lock: bool) -> TherapySession | None:
    return db.scalar(_BY_ID_LOCKED if lock else _BY_ID, {"session_id": session_id})


def get_session(
    db: Session, *, clinician: Clinician, session_id: int, lock: bool = False
) -> TherapySession:
    session = _row(db, session_id, lock)
    if session is None or not (clinician.is_admin or session.clinician_id == clinician.id):
        raise NotFound(f"session {session_id} not found")
    return session


def session_for_device(
    db: Session, *, session_id: int, token: str | None, device: str, lock: bool = False
) -> TherapySession:
    """The session a scale or robot token belongs to; wrong, other or expired tokens fail."""
    if not token:
        raise Unauthorized(f"send the session's {device} token as a bearer token")
    session = _row(db, session_id, lock)
    # A missing session, or one whose protocol has no such device, answers as a wrong token
    # does: a device token tells no one which session ids exist (issue 9).
    expected = (None if session is None else getattr(session, f"{device}_token_hash")) or ""
    if not hmac.compare_digest(expected, token_hash(token)) or session is None:
        raise Forbidden(f"this is not session {session_id}'s {device} token")
    if session.status in ENDED:
        raise Unauthorized(
            f"the {device} token has expired: session {session_id} is {session.status}"
        )
    return session


def machine_of(session: TherapySession) -> SessionMachine:
    return SessionMachine.from_json(session.state)


def machine_to_change(session: TherapySession) -> SessionMachine:
    """The machine of a session this transaction has locked, to change and store."""
    return machines.take(session, machine_of)


def events_of(db: Session, *, session_id: int, after: int = 0, limit: int | None = None):
    query = (
        select(SessionEvent)
        .where(SessionEvent.session_id == session_id, SessionEvent.seq > after)
        .order_by(SessionEvent.seq)
    )
    if limit is not None:
        query = query.limit(limit)
    return list(db.scalars(query))


def last_seqs(db: Session, *, session_ids: list[int]) -> dict[int, int]:
    """Each session's newest sequence number, in one query (what streams poll)."""
    query = select(TherapySession.id, TherapySession.last_seq).where(
        TherapySession.id.in_(session_ids)
    )
    return {session_id: seq for session_id, seq in db.execute(query)}


# --- appending -------------------------------------------------------------------------


@dataclass(frozen=True)
class Logged:
    """An entry as the log stores it: when it was recorded, and a device's idempotency key."""

    entry: Entry
    recorded_at: datetime
    key: str | None = None
    body_hash: str | None = None


# A session's log and row are written with Core, by statements built once: the ORM's flush
# (its unit of work, the identity map's bookkeeping) cost more than the statements themselves.
_EVENTS = SessionEvent.__table__
_SESSIONS = TherapySession.__table__
_INSERT_ENTRY = insert(_EVENTS)
# What appending keeps on the row, and the devices' last-heard times (a device's post
# appends as it is heard): written from the row, locked by this transaction, in one UPDATE.
_KEPT = (
    "last_seq",
    "state",
    "status",
    "exercise_total",
    "updated_at",
    "started_at",
    "ended_at",
    "behaviour",
    "windows_closed",
    "active_seconds",
    "window_ends_at",
    "robot_seen_at",
    "scale_seen_at",
    "mocap_seen_at",
)
_UPDATE_ROW = (
    update(_SESSIONS)
    .where(_SESSIONS.c.id == bindparam("row_id"))
    .values({name: bindparam(name) for name in _KEPT})
)
# On PostgreSQL the same UPDATE sends the other workers' NOTIFY (notify.py), delivered at
# commit as a statement of its own would be: a round trip and a statement's client-side work
# (psycopg's adaptation, SQLAlchemy's execution) less a post.
_UPDATE_ROW_NOTIFYING = _UPDATE_ROW.returning(
    func.pg_notify(literal(CHANNEL), bindparam("notify_payload"))
)

# On PostgreSQL a post's entries go in with that UPDATE, in one statement: the INSERT in a
# WITH (PostgreSQL runs it once, to completion, whatever the UPDATE reads), its rows read
# from one JSON array (json_to_recordset), so one statement, prepared once, takes a batch of
# any size without a parameter an entry. A round trip and a statement's client-side work
# less a post; the rows and the row are those the two statements wrote.
_ENTRY_COLUMNS = ("seq", "type", "at", "recorded_at", "data", "idempotency_key", "body_hash")
_ENTRIES = (
    func.json_to_recordset(bindparam("entries", type_=JSON))
    .table_valued(*(column(name, _EVENTS.c[name].type) for name in _ENTRY_COLUMNS))
    .render_derived(with_types=True)
)
_APPEND_NOTIFYING = _UPDATE_ROW_NOTIFYING.add_cte(
    insert(_EVENTS)
    .from_select(
        ["session_id", *_ENTRY_COLUMNS],
        select(bindparam("row_id", type_=_EVENTS.c.session_id.type), *_ENTRIES.c),
    )
    .cte("logged")
)
_UTC = UTCDateTime()


def _holds_nul(data: Any) -> bool:
    """Whether a NUL may be in ``data``'s strings, keys included."""
    # repr shows a NUL as \x00, in one C call; a typed backslash-x00 says yes as well, which
    # costs only the two statements.
    return "\\x00" in repr(data)


def _as_json_entry(row: dict[str, Any]) -> dict[str, Any]:
    """A log row as json_to_recordset reads it: its times ISO 8601, checked as the column's."""
    return {
        **row,
        "at": _UTC.process_bind_param(row["at"], None).isoformat(),
        "recorded_at": _UTC.process_bind_param(row["recorded_at"], None).isoformat(),
    }


_HEARD = {
    name: update(_SESSIONS)
    .where(_SESSIONS.c.id == bindparam("row_id"))
    .values({name: bindparam(name)})
    for name in ("robot_seen_at", "scale_seen_at", "mocap_seen_at")
}


def append_log(
    db: Session,
    session: TherapySession,
    machine: SessionMachine,
    logged: list[Logged],
    *,
    now: datetime,
    heard: str | None = None,
) -> list[dict[str, Any]]:
    """The one way into a session's log: append entries, keep the row's summary and the
    machine's new state, in this transaction; returns the entries as stored. ``heard``: the
    device (scale, robot, mocap) whose post this is, heard ``now``."""
    # Not the state: it is replaced, and a row looked up to change comes without it.
    kept: dict[str, Any] = {name: getattr(session, name) for name in _KEPT if name != "state"}
    loaded = dict(kept)
    if heard is not None:
        kept[f"{heard}_seen_at"] = now
    rows = []
    for item in logged:
        entry = item.entry
        kept["last_seq"] += 1
        rows.append(
            {
                "session_id": session.id,
                "seq": kept["last_seq"],
                "type": entry.type,
                "at": entry.at,
                "recorded_at": item.recorded_at,
                "data": entry.data,
                "idempotency_key": item.key,
                "body_hash": item.body_hash,
            }
        )
        kept.update(summary.from_entry(entry.type, entry.at, entry.data))
    kept["state"] = machine.to_json()
    kept["status"] = machine.status
    kept["exercise_total"] = machine.exercise_total
    kept.update(summary.from_state(kept["state"]))
    kept["updated_at"] = now
    # Handed to this worker's streams at commit; on PostgreSQL, NOTIFYed with the UPDATE.
    notice = (
        announce(db, session_id=session.id, seq=kept["last_seq"], events=rows) if rows else None
    )
    connection = db.connection()
    row = {"row_id": session.id, **kept}
    # json_to_recordset cannot read a NUL (\u0000) that a json column stores: entries with
    # one (a note may hold it) take the INSERT and the UPDATE apart, as SQLite's always do.
    if notice is not None and not _holds_nul([r["data"] for r in rows]):
        entries = [_as_json_entry(r) for r in rows]
        connection.execute(_APPEND_NOTIFYING, {**row, "notify_payload": notice, "entries": entries})
    else:
        if rows:
            connection.execute(_INSERT_ENTRY, rows)
        if notice is None:  # SQLite (or nothing appended)
            connection.execute(_UPDATE_ROW, row)
        else:
            connection.execute(_UPDATE_ROW_NOTIFYING, {**row, "notify_payload": notice})
    # The loaded row is told what was written, as if read back: the ORM has nothing to flush.
    # Of an unmodified row, only the values that changed (each costs some ten calls a post).
    changed_only = not instance_state(session).modified
    for name, value in kept.items():
        if not (changed_only and value is loaded.get(name)):
            set_committed_value(session, name, value)
    # A kept machine whose transaction rolls back is stale by the row's last_seq and
    # updated_at (machines.py).
    machines.keep(session, machine)
    return rows


def heard(db: Session, session: TherapySession, device: str, now: datetime) -> None:
    """The device (scale, robot, mocap) was heard ``now``: its column of the locked row,
    written at once by a statement built for it (a post that appends writes it with the row:
    append_log's ``heard``)."""
    column = f"{device}_seen_at"
    db.connection().execute(_HEARD[column], {"row_id": session.id, column: now})
    set_committed_value(session, column, now)


def append_entries(
    db: Session,
    session: TherapySession,
    machine: SessionMachine,
    entries: list[Entry],
    *,
    now: datetime,
    key: str | None = None,
    body_hash: str | None = None,
    heard: str | None = None,
) -> list[dict[str, Any]]:
    """Append what the machine just produced; the input's own entry carries the key."""
    logged = [Logged(e, now, key, body_hash) if e.input else Logged(e, now) for e in entries]
    return append_log(db, session, machine, logged, now=now, heard=heard)


def _time(
    session: TherapySession,
    machine: SessionMachine,
    at: datetime | None,
    now: datetime,
    *,
    required: bool,
) -> datetime:
    """The time a control happens: the server's for live sessions, the client's otherwise.

    Sent without a time, it happens where the session's clock is if that is ahead: a live
    session's clock may run ahead of this server's (another worker's clock, a tick's), a
    simulated one's is the client's, and a control must not be refused for that.
    """
    clock = machine.clock_time()
    if session.clock == "live":
        if at is not None:
            raise Invalid("a live session follows the server's clock; leave out 'at'")
        return now if clock is None else max(now, clock)
    if at is not None:
        return at
    if required:
        raise Invalid("a simulated session needs the time: give 'at' (ISO 8601)")
    return now if clock is None else clock  # not started: the machine refuses what needs it


def act(
    db: Session,
    *,
    session: TherapySession,
    action: str,
    now: datetime,
    at: datetime | None = None,
    data: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """A clinician's control (start, pause, stop, override, a note...) on a locked session.

    ``clock`` moves a simulated session's clock to ``at``, closing the windows that ended.
    """
    kind = ACTIONS[action]
    if action == "clock" and session.clock != "simulated":
        raise Conflict("only simulated sessions take clock calls; live ones follow the server")
    machine = machine_to_change(session)
    when = _time(session, machine, at, now, required=kind.needs_time)
    return append_entries(db, session, machine, kind.apply(machine, when, data or {}), now=now)


def record_survey(
    db: Session, *, session: TherapySession, survey: SurveyIn, now: datetime
) -> list[dict[str, Any]]:
    """The patient's post-session survey, its answers checked against the session's space."""
    space = machine_of(session).engine.space
    data: dict[str, Any] = {
        "preferred": space.as_dict(space.check(survey.preferred)),
        "ratings": survey.ratings,
    }
    if survey.acceptable:
        data["acceptable"] = survey_intervals(space, survey.acceptable)
    return act(db, session=session, action="survey", now=now, data=data)


def exercise_body_hash(event: ExerciseEventIn) -> str:
    body = {
        "occurred_at": event.occurred_at.isoformat(),
        "count": event.count,
        "weight_grams": event.weight_grams,
    }
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def post_exercises(
    db: Session,
    *,
    session: TherapySession,
    events: list[ExerciseEventIn],
    now: datetime,
    settings: Settings,
) -> list[dict[str, Any]]:
    """Count a scale's exercise events exactly once each; one result per event, in order.
    The scale is heard (its readiness, robot_status.py). A batch (a bridge's spool after an
    outage) appends to the log once: one INSERT of all its entries, one UPDATE of the row."""
    machine = machine_to_change(session)
    logged: list[Logged] = []
    keys = [e.id for e in events]
    stored = {
        key: body_hash
        # On the transaction's connection: nothing the ORM holds bears on it (the log is
        # written with Core), so no autoflush first.
        for key, body_hash in db.connection().execute(
            _RECEIVED, {"session_id": session.id, "keys": keys}
        )
    }
    results: dict[int, dict[str, Any]] = {}
    seen: dict[str, str] = {}
    # Counted in time order, so a batch sent from a spool may come in any order.
    order = sorted(range(len(events)), key=lambda i: events[i].occurred_at)
    for i in order:
        event = events[i]
        digest = exercise_body_hash(event)
        previous = stored.get(event.id, seen.get(event.id))
        if previous is not None:
            if previous != digest:
                raise Conflict(
                    f"event {event.id!r} was already received with a different body; "
                    "an id identifies one event"
                )
            results[i] = {"id": event.id, "status": "duplicate"}
            continue
        seen[event.id] = digest
        at = event.occurred_at
        if session.clock == "live":
            ahead = (at - now).total_seconds()
            if ahead > settings.live_clock_tolerance_seconds:
                raise Invalid(
                    f"event {event.id!r}: occurred_at {at.isoformat()} is {ahead:.0f} s ahead "
                    f"of the server's clock (at most {settings.live_clock_tolerance_seconds:.0f}"
                    " s allowed): check the scale computer's clock"
                )
            if machine.started is not None and at.timestamp() < machine.started:
                results[i] = {
                    "id": event.id,
                    "status": "rejected",
                    "reason": "it happened before the session started",
                }
                seen.pop(event.id)
                continue
            # A live session counts in the window running now: an event from a bridge's spool
            # after an outage is late, not lost, and one slightly ahead is not yet due.
            at = max(min(at, now), machine.clock_time() or now)
        try:
            entries, counted = machine.exercise(
                at, event.count, event.weight_grams, event.occurred_at.isoformat()
            )
        except SessionStateError as exc:
            if session.clock == "simulated" and isinstance(exc, TimeWentBackwards):
                raise Conflict(f"event {event.id!r}: {exc}") from None
            results[i] = {"id": event.id, "status": "rejected", "reason": str(exc)}
            continue
        key, body_hash = (event.id, digest) if counted else (None, None)
        logged += [Logged(e, now, key, body_hash) if e.input else Logged(e, now) for e in entries]
        if counted:
            results[i] = {"id": event.id, "status": "accepted"}
        else:
            results[i] = {
                "id": event.id,
                "status": "rejected",
                "reason": f"not counted: the session is {machine.status}",
            }
            seen.pop(event.id)
    if logged:
        append_log(db, session, machine, logged, now=now, heard="scale")
    else:  # nothing to append (duplicates, refusals): the machine is as the row stored it
        heard(db, session, "scale", now)
        machines.keep(session, machine)
    return [results[i] for i in range(len(events))]


_DUE = (
    select(TherapySession.id, TherapySession.window_ends_at)
    .where(
        TherapySession.clock == "live",
        TherapySession.status == "running",
        TherapySession.window_ends_at <= bindparam("now"),
    )
    .order_by(TherapySession.window_ends_at)
)
# Of the windows still to end: one due but skipped (held) waits for the next tick as before.
_NEXT_END = select(func.min(TherapySession.window_ends_at)).where(
    TherapySession.clock == "live",
    TherapySession.status == "running",
    TherapySession.window_ends_at > bindparam("now"),
)
# Windows ending this close together are closed in one tick: a tick has its own cost.
TICK_AT_LEAST_SECONDS = 0.02
# A window whose session's machine this worker does not keep is left this long to the worker
# that keeps it (the one its device posts to): closed here, it would cost a rebuild from the
# state and, there, a catch-up that runs the learner's update and choice again.
KEEPER_SECONDS = 1.0


@dataclass(frozen=True)
class ClosedAhead:
    """A session's windows closed outside the write turn, from its row as it was at ``seq``
    and ``updated_at``: stored only if the row is still so (else closed again in the turn)."""

    seq: int
    updated_at: datetime
    machine: SessionMachine
    when: datetime
    entries: list[Entry]

    def still_fits(self, session: TherapySession) -> bool:
        return (self.seq, self.updated_at) == (session.last_seq, session.updated_at)


def _tick(machine: SessionMachine, now: datetime) -> tuple[datetime, list[Entry]]:
    """The server's clock moves a session to ``now`` (or to its own clock, if ahead)."""
    when = max(now, machine.clock_time() or now)
    return when, machine.tick(when, source="server")


def close_ahead(factory: sessionmaker, session_id: int, now: datetime) -> ClosedAhead | None:
    """Close a due session's windows in a read-only transaction (no write turn): the learner
    computes while posts take their turns. None if the session is not due any more."""
    with factory(bind=reader(factory.kw["bind"])) as db:
        # A rebuild reads the state in this read transaction's snapshot, as the row was.
        session = db.scalar(_TO_CHANGE, {"session_id": session_id})
        if session is None or session.status != "running" or not _due(session, now):
            return None
        # Taken from the kept machines: stored below, it is kept again; not stored (the
        # row moved on meanwhile), it is dropped. A post coming in meanwhile rebuilds its
        # machine from the row (rare while the write turn is short).
        machine = machine_to_change(session)
        seq, updated_at = session.last_seq, session.updated_at
    return ClosedAhead(seq, updated_at, machine, *_tick(machine, now))


def _due(session: TherapySession, now: datetime) -> bool:
    return session.window_ends_at is not None and session.window_ends_at <= now


def tick_live_sessions(factory: sessionmaker, now: datetime | None = None) -> list[int]:
    """Close the windows of live sessions whose time has passed; returns the changed ids.

    Only sessions whose running window has ended are visited: an idle session costs one
    indexed look-up a tick. Workers tick side by side: a session another worker (or a
    request) holds is skipped, and its window end is still due at the next tick. A worker
    closes at once the windows of the sessions whose machines it keeps, the others only
    KEEPER_SECONDS late, when the worker that keeps them has not closed them.

    On SQLite, where this process's writers take turns (app/db.py), a window is closed
    before the turn is taken and only stored in it: the learner's update and choice (most
    of a close, some 7 ms) no longer keep every post waiting. On PostgreSQL a session's
    row lock holds up no one else's posts, and closing under it keeps two workers from
    both closing the same window.
    """
    now = now or utcnow()
    engine = factory.kw["bind"]
    with factory(bind=reader(engine)) as db:
        due = list(db.execute(_DUE, {"now": now}))
    url, left = str(engine.url), now - timedelta(seconds=KEEPER_SECONDS)
    ids = [i for i, ends_at in due if ends_at <= left or machines.keeps(url, i)]
    takes_turns = engine.dialect.name == "sqlite"
    changed = []
    for session_id in ids:
        ahead = close_ahead(factory, session_id, now) if takes_turns else None
        with factory() as db, db.begin():
            session = db.scalar(_BY_ID_UNLESS_LOCKED, {"session_id": session_id})
            if session is None or not _due(session, now):
                continue  # skipped, or another worker (or a post) closed it meanwhile
            if ahead is not None and ahead.still_fits(session):
                machine, when, entries = ahead.machine, ahead.when, ahead.entries
            else:
                machine = machine_to_change(session)
                when, entries = _tick(machine, now)
            if entries:
                append_entries(db, session, machine, entries, now=when)
                changed.append(session_id)
    return changed


def seconds_to_next_window_end(factory: sessionmaker, now: datetime, longest: float) -> float:
    """How long the ticker may sleep: until the next live window ends, at most ``longest``."""
    # Ticking as windows end, not once a second, closes them a few at a time between the
    # posts, and before their sessions' next posts, which would close them in their own
    # write turn (the learner's work included).
    with factory(bind=reader(factory.kw["bind"])) as db:
        next_end = db.scalar(_NEXT_END, {"now": now})
    if next_end is None:
        return longest
    return min(longest, max(TICK_AT_LEAST_SECONDS, (next_end - now).total_seconds()))


# --- checking --------------------------------------------------------------------------


def replay_mismatches(
    log: list[Entry], state: dict[str, Any], *, kept: str = "the stored engine state"
) -> tuple[SessionMachine, list[str]]:
    """Replay a log's inputs through a fresh machine: where it differs from the log and from
    the state ``kept`` with it. Raises what the machine raises on an input it cannot take."""
    machine, entries = replay(log)
    mismatches = []
    for seq, (logged, replayed) in enumerate(zip(log, entries, strict=False), start=1):
        if (logged.type, logged.at, as_json(logged.data)) != (
            replayed.type,
            replayed.at,
            as_json(replayed.data),
        ):
            mismatches.append(f"entry {seq}: logged {logged.type}, replay gives {replayed.type}")
    if len(log) != len(entries):
        mismatches.append(f"the log has {len(log)} entries, the replay {len(entries)}")
    replayed_state = machine.to_json()
    if "seed" not in state:  # stored before the machine kept it (the created entry has it)
        replayed_state.pop("seed", None)
    if as_json(replayed_state) != as_json(state):
        mismatches.append(f"{kept} differs from the replayed one")
    return machine, mismatches


def verify(db: Session, *, session: TherapySession) -> dict[str, Any]:
    """Replay the log's inputs through a fresh machine and compare with what is stored."""
    log = [_as_entry(e) for e in events_of(db, session_id=session.id)]
    _, mismatches = replay_mismatches(log, session.state)
    return {"entries": len(log), "consistent": not mismatches, "mismatches": mismatches[:20]}

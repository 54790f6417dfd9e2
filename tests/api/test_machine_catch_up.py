"""A worker's kept machine that another worker's appends left behind is caught up from the
entries logged since, and is then exactly the machine a rebuild from the stored state gives."""

from __future__ import annotations

import copy
import threading
import time
from datetime import timedelta

import pytest
from sqlalchemy import event, select

from app.sessions import machines, service
from app.sessions.machine import SessionMachine
from app.sessions.models import TherapySession


def _key(app, session_id: int) -> tuple[str, int]:
    return str(app.state.engine.url), session_id


def _take(app, session_id: int, rebuild):
    """The machine a request locking the session would get, and the state stored with it."""
    with app.state.sessionmaker() as db, db.begin():
        row = db.scalar(select(TherapySession).where(TherapySession.id == session_id))
        machine = machines.take(row, rebuild)
        return machine, row.state


def _no_rebuild(_row):
    pytest.fail("the kept machine was rebuilt from the stored state")


def test_a_machine_left_behind_is_caught_up_to_what_a_rebuild_gives(
    app, make_patient, make_session
):
    session = make_session(make_patient(), learner="thompson", clock="simulated")
    session.control("start", at=session.at(0))
    session.exercises(*(session.event(f"a{i}", 2 + 5 * i) for i in range(4)))
    # This worker's machine as it stood; then "another worker" goes on for several windows.
    behind = copy.deepcopy(machines._kept[_key(app, session.id)])
    for window in range(1, 5):
        session.exercises(*(session.event(f"b{window}-{i}", 30 * window + 3 * i) for i in range(3)))
    session.clock(155)
    machines._kept[_key(app, session.id)] = behind
    assert behind[0] < session.read()["last_seq"]

    caught_up, stored = _take(app, session.id, _no_rebuild)
    assert caught_up is behind[2]
    assert caught_up.to_json() == stored == SessionMachine.from_json(stored).to_json()
    machines._kept.pop(_key(app, session.id), None)

    # Caught up or rebuilt, the session goes on the same and still replays to its state.
    session.exercises(session.event("c1", 160))
    assert session.client.get(session.url("/verify"), headers=session.clinician).json()[
        "consistent"
    ]


def test_a_transaction_that_rolls_back_keeps_no_machine(app, make_patient, make_session):
    session = make_session(make_patient(), learner="thompson", clock="simulated")
    session.control("start", at=session.at(0))
    rebuilt = []  # the first take finds the machine the start kept

    def rebuild(row):
        rebuilt.append(row.id)
        return service.machine_of(row)

    with app.state.sessionmaker() as db:
        db.begin()
        row = db.scalar(select(TherapySession).where(TherapySession.id == session.id))
        machine = machines.take(row, rebuild)
        entries = machine.tick(row.updated_at, source="clinician")
        service.append_entries(db, row, machine, entries, now=row.updated_at)
        db.rollback()
    assert _key(app, session.id) not in machines._kept
    machine, stored = _take(app, session.id, rebuild)
    assert rebuilt == [session.id] and machine.to_json() == stored


def _selects_of_the_row(app) -> list[str]:
    """The SELECTs of the session row the engine sends from now on."""
    sent: list[str] = []

    @event.listens_for(app.state.engine, "before_cursor_execute")
    def _seen(_conn, _cursor, statement, _params, _context, _many):
        if statement.lstrip().upper().startswith("SELECT") and "FROM therapy_session" in statement:
            sent.append(statement)

    return sent


def test_a_post_on_the_kept_machine_does_not_read_the_stored_state(app, make_patient, make_session):
    session = make_session(make_patient(), learner="thompson", clock="simulated")
    session.control("start", at=session.at(0))
    session.exercises(session.event("a0", 2))
    selects = _selects_of_the_row(app)
    assert session.exercises(session.event("a1", 4))["exercise_total"] == 2
    assert selects and not [s for s in selects if "therapy_session.state" in s]
    assert session.client.get(session.url("/verify"), headers=session.clinician).json()[
        "consistent"
    ]


def test_a_post_after_another_workers_write_rebuilds_from_the_state_it_stored(
    app, make_patient, make_session, monkeypatch
):
    """Another worker appends while this one's post waits for the row: the post must not
    use its kept machine nor any state read before the row was its own."""
    session = make_session(make_patient(), learner="thompson", clock="simulated")
    session.control("start", at=session.at(0))
    session.exercises(*(session.event(f"a{i}", 2 + 5 * i) for i in range(4)))
    assert _key(app, session.id) in machines._kept  # this worker's machine, soon behind
    monkeypatch.setattr(machines, "CATCH_UP", 0)  # behind at all: rebuilt from the state
    rebuilt: list[dict] = []

    def machine_of(row):
        rebuilt.append(row.state)
        return SessionMachine.from_json(row.state)

    monkeypatch.setattr(service, "machine_of", machine_of)
    answers: list[dict] = []
    with app.state.sessionmaker() as other, other.begin():
        # The other worker: it locks the row, closes a window and counts two exercises.
        row = other.scalar(
            select(TherapySession).where(TherapySession.id == session.id).with_for_update()
        )
        theirs = SessionMachine.from_json(row.state)
        entries = theirs.tick(session.start + timedelta(seconds=40), source="clinician")
        for second in (41, 42):
            at = session.start + timedelta(seconds=second)
            entries += theirs.exercise(at, 1, None, at.isoformat())[0]
        service.append_entries(other, row, theirs, entries, now=row.updated_at)
        other.info.pop(machines._STORED)  # kept by the other worker, not this one
        post = threading.Thread(
            target=lambda: answers.append(session.exercises(session.event("c1", 45)))
        )
        post.start()
        time.sleep(0.5)  # the post waits for the row (PostgreSQL) or the write turn (SQLite)
        stored = theirs.to_json()
    post.join(10)
    assert answers == [
        {"results": [{"id": "c1", "status": "accepted", "reason": None}], "exercise_total": 7}
    ]
    assert rebuilt == [stored]
    log = session.events()
    assert [e["seq"] for e in log] == list(range(1, len(log) + 1))
    assert [e["type"] for e in log].count("exercise_counted") == 7
    assert session.client.get(session.url("/verify"), headers=session.clinician).json()[
        "consistent"
    ]

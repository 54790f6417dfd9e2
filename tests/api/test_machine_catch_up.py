"""A worker's kept machine that another worker's appends left behind is caught up from the
entries logged since, and is then exactly the machine a rebuild from the stored state gives."""

from __future__ import annotations

import copy

import pytest
from sqlalchemy import select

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

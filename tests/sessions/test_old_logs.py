"""Logs recorded before a learner changed replay exactly as they ran, with the old learner."""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

import pytest

from app.sessions.machine import Entry, SessionMachine
from app.sessions.service import replay_mismatches

FIXTURES = Path(__file__).parent / "fixtures"
# Two thompson sessions of one simulated patient, the second from the first's patient prior:
# version 1 recorded by the code at commit 7467110 (before learners had versions), version 2
# at 563ff3a, version 3 at 9081175 and version 4 at 7e86bce from the same inputs (the
# exercises counted and the clock; versions 3 and 4's second session from their own first's
# patient prior).
OLD = {
    version: json.loads((FIXTURES / f"thompson_v{version}_logs.json").read_text())
    for version in (1, 2, 3, 4)
}
SESSIONS = [
    pytest.param(session, id=f"v{version}-{which}")
    for version, fixture in OLD.items()
    for session, which in zip(fixture["sessions"], ("first", "from-its-prior"), strict=True)
]


def entries(log: list[dict]) -> list[Entry]:
    return [Entry(e["type"], datetime.fromisoformat(e["at"]), e["data"]) for e in log]


@pytest.mark.parametrize("session", SESSIONS)
def test_an_old_thompson_log_replays_to_the_same_entries_and_state(session):
    machine, mismatches = replay_mismatches(entries(session["log"]), session["state"])
    assert mismatches == []
    assert machine.status == "finished"


@pytest.mark.parametrize("session", SESSIONS)
def test_an_old_thompson_snapshot_restores_and_goes_on_as_stored(session):
    machine = SessionMachine.from_json(session["state"])
    assert json.loads(json.dumps(machine.to_json())) == session["state"]

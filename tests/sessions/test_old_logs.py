"""Logs recorded before a learner changed replay exactly as they ran, with the old learner."""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

import pytest

from app.sessions.machine import Entry, SessionMachine
from app.sessions.service import replay_mismatches

# Two thompson sessions of one simulated patient, the second from the first's patient prior,
# recorded by the code at commit 7467110 (before learners had versions).
OLD = json.loads((Path(__file__).parent / "fixtures" / "thompson_v1_logs.json").read_text())


def entries(log: list[dict]) -> list[Entry]:
    return [Entry(e["type"], datetime.fromisoformat(e["at"]), e["data"]) for e in log]


@pytest.mark.parametrize("session", OLD["sessions"], ids=["first", "from-its-prior"])
def test_an_old_thompson_log_replays_to_the_same_entries_and_state(session):
    machine, mismatches = replay_mismatches(entries(session["log"]), session["state"])
    assert mismatches == []
    assert machine.status == "finished"


@pytest.mark.parametrize("session", OLD["sessions"], ids=["first", "from-its-prior"])
def test_an_old_thompson_snapshot_restores_and_goes_on_as_stored(session):
    machine = SessionMachine.from_json(session["state"])
    assert json.loads(json.dumps(machine.to_json())) == session["state"]

"""A batch of exercise events (a bridge's spool after an outage) is stored as one append to the
log, and reads as the same events posted one by one would: results, log, totals, stream."""

from __future__ import annotations

import json
import re
import time
from collections import Counter

from sqlalchemy import event
from test_session_events import read_stream

SPOOL = 50  # events, three seconds apart: across five of the session's 30 s windows


# A write of a table, also inside a WITH (PostgreSQL's append); not a SELECT's FOR UPDATE.
WRITE = re.compile(r"\b(?:INSERT INTO|(?<!FOR )UPDATE) (\w+)")


def written(engine) -> Counter:
    """The writes the engine sends from now on, by verb and table, and (``"statements"``)
    how many statements write."""
    counts: Counter = Counter()

    @event.listens_for(engine, "before_cursor_execute")
    def _count(_conn, _cursor, statement, _params, _context, _many):
        writes = [(m[0].split()[0], m[1]) for m in WRITE.finditer(statement)]
        counts.update(writes)
        counts["statements"] += bool(writes)

    return counts


def appended(engine) -> dict:
    """What one append writes: an entry and the row, one statement on PostgreSQL."""
    one = engine.dialect.name == "postgresql"
    return {("INSERT", "session_event"): 1, ("UPDATE", "therapy_session"): 1, "statements": 2 - one}


def test_a_spool_of_events_is_one_write_and_reads_as_the_events_one_by_one(app, running):
    s = running
    spool = [s.event(f"e{n}", 2 + 3 * n) for n in range(SPOOL)]
    before = s.events()
    with s.client.stream("GET", s.url("/stream"), headers=s.clinician) as response:
        lines = response.iter_lines()
        deadline = time.monotonic() + 20
        read_stream(lines, before[-1]["seq"], deadline)
        writes = written(app.state.engine)
        answer = s.exercises(*spool)
        assert dict(writes) == appended(app.state.engine)
        log = s.events()
        pushed = read_stream(lines, log[-1]["seq"], deadline)
    assert answer == {
        "results": [{"id": e["id"], "status": "accepted", "reason": None} for e in spool],
        "exercise_total": SPOOL,
    }
    new = log[len(before) :]
    assert [e["seq"] for e in log] == list(range(1, len(log) + 1))
    assert [json.loads(e["data"]) for e in pushed] == new
    counted = [e for e in new if e["type"] == "exercise_counted"]
    assert [e["data"]["occurred_at"] for e in counted] == [e["occurred_at"] for e in spool]
    assert [e["data"]["exercise_total"] for e in counted] == list(range(1, SPOOL + 1))
    # The windows the spool crossed closed between its events, each once and in time order.
    closed = [e for e in new if e["type"] == "window_closed"]
    assert [e["data"]["index"] for e in closed] == [0, 1, 2, 3]
    assert [e["at"] for e in new] == sorted(e["at"] for e in new)
    session = s.read()
    assert session["exercise_total"] == SPOOL and session["last_seq"] == log[-1]["seq"]
    assert [w["exercises"] for w in session["windows"][:4]] == [10, 10, 10, 10]
    assert s.client.get(s.url("/verify"), headers=s.clinician).json()["consistent"] is True
    # The spool sent again (its answer was lost) is all duplicates, and stores nothing.
    again = s.exercises(*spool)
    assert {r["status"] for r in again["results"]} == {"duplicate"}
    assert s.events() == log


def test_a_mixed_batch_answers_each_event_and_stores_only_what_counted(running):
    s = running
    s.exercises(s.event("old", 860))
    batch = [
        s.event("after-end", 905),  # the session's 15 minutes end at 900 s
        s.event("old", 860),
        s.event("late-1", 880),
        s.event("late-1", 880),
        s.event("late-2", 895, count=2),
        s.event("long-after", 1000),
    ]
    answer = s.exercises(*batch)
    statuses = [(r["id"], r["status"]) for r in answer["results"]]
    assert statuses == [
        ("after-end", "rejected"),
        ("old", "duplicate"),
        ("late-1", "accepted"),
        ("late-1", "duplicate"),
        ("late-2", "accepted"),
        ("long-after", "rejected"),
    ]
    assert answer["exercise_total"] == 4
    session = s.read()
    assert (session["status"], session["end_reason"]) == ("finished", "session length reached")
    counted = [e["data"] for e in s.events() if e["type"] == "exercise_counted"]
    assert [(c["occurred_at"], c["count"]) for c in counted] == [
        (batch[1]["occurred_at"], 1),
        (batch[2]["occurred_at"], 1),
        (batch[4]["occurred_at"], 2),
    ]
    assert s.client.get(s.url("/verify"), headers=s.clinician).json()["consistent"] is True
    # The end is logged between the last event counted and the first refused, at 900 s.
    types = [e["type"] for e in s.events()]
    assert types[-2:] == ["window_closed", "finished"]
    assert s.events()[-1]["at"] == s.at(900).replace("+00:00", "Z")

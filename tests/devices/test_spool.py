"""The spool: what is pending survives a restart, keys are never reused, damage is survivable."""

from __future__ import annotations

import json
from datetime import UTC, datetime

import pytest

from app.devices.common.spool import SpoolError
from app.devices.scale.spool import ScaleSpool

AT = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)


def add(spool: ScaleSpool, grams: float) -> dict:
    return spool.add(occurred_at=AT, count=1, weight_grams=grams)


def test_pending_events_survive_a_restart_in_order_under_the_same_keys(tmp_path):
    path = tmp_path / "spool.jsonl"
    spool = ScaleSpool(path, session_id=3)
    events = [add(spool, 6.2 * i) for i in range(1, 5)]
    spool.settle([(events[1]["id"], "accepted", None)])
    spool.close()
    again = ScaleSpool(path, session_id=3)
    assert again.resumed and again.bridge_id == spool.bridge_id
    assert again.pending() == [events[0], events[2], events[3]]
    assert again.baseline_grams == pytest.approx(24.8)
    assert add(again, 31.0)["id"] == f"{spool.bridge_id}-5"  # never a key used before
    again.close()


def test_keys_are_not_reused_once_everything_was_sent(tmp_path):
    path = tmp_path / "spool.jsonl"
    spool = ScaleSpool(path, session_id=3)
    sent = [add(spool, 6.2), add(spool, 12.4)]
    spool.settle([(e["id"], "duplicate", None) for e in sent])
    spool.close()
    records = [json.loads(line) for line in path.read_text().splitlines()]
    assert [r["type"] for r in records] == ["spool", "state"]  # rewritten: nothing pending
    again = ScaleSpool(path, session_id=3)
    assert len(again) == 0
    assert add(again, 18.6)["id"].endswith("-3")
    again.close()


def test_a_new_spool_gets_a_new_bridge_id(tmp_path):
    one = ScaleSpool(tmp_path / "a.jsonl", session_id=1)
    two = ScaleSpool(tmp_path / "b.jsonl", session_id=1)
    assert one.bridge_id != two.bridge_id
    one.close()
    two.close()


def test_a_torn_last_line_is_skipped(tmp_path, caplog):
    path = tmp_path / "spool.jsonl"
    spool = ScaleSpool(path, session_id=3)
    kept = add(spool, 6.2)
    spool.close()
    with path.open("a") as file:
        file.write('{"type": "event", "seq": 2, "ev')  # a bridge died mid-write
    again = ScaleSpool(path, session_id=3)
    assert again.pending() == [kept]
    assert "not a spool record" in caplog.text
    again.close()


def test_the_file_is_appended_to_as_events_come_and_go(tmp_path):
    path = tmp_path / "spool.jsonl"
    spool = ScaleSpool(path, session_id=3)
    event = add(spool, 6.2)
    spool.settle([(event["id"], "rejected", "the session is paused")])
    spool.note(baseline_grams=0.0)
    kinds = [json.loads(line)["type"] for line in path.read_text().splitlines()]
    assert kinds == ["spool", "state", "event", "done", "state"]
    spool.close()


def test_another_sessions_spool_or_a_stranger_file_is_refused(tmp_path):
    path = tmp_path / "spool.jsonl"
    ScaleSpool(path, session_id=3).close()
    with pytest.raises(SpoolError, match="session 3"):
        ScaleSpool(path, session_id=4)
    stranger = tmp_path / "notes.txt"
    stranger.write_text('{"type": "shopping", "version": 1}\n')
    with pytest.raises(SpoolError, match="not an Attune scale spool"):
        ScaleSpool(stranger, session_id=3)


def test_two_bridges_cannot_share_a_spool(tmp_path):
    path = tmp_path / "spool.jsonl"
    first = ScaleSpool(path, session_id=3)
    with pytest.raises(SpoolError, match="in use"):
        ScaleSpool(path, session_id=3)
    first.close()
    ScaleSpool(path, session_id=3).close()


def test_only_a_servers_answer_settles_an_event(tmp_path):
    spool = ScaleSpool(tmp_path / "spool.jsonl", session_id=3)
    event = add(spool, 6.2)
    with pytest.raises(ValueError):
        spool.settle([(event["id"], "pending", None)])
    assert len(spool) == 1
    spool.close()


def test_held_and_restamped_events_survive_a_restart_and_leave_only_when_decided(tmp_path):
    path = tmp_path / "spool.jsonl"
    spool = ScaleSpool(path, session_id=3)
    local = spool.add(occurred_at=AT, count=1, weight_grams=6.2, clock="local")
    refused = add(spool, 12.4)
    assert [e["id"] for e in spool.unstamped()] == [local["id"]]
    server_time = AT.replace(minute=10)
    spool.restamp(local["id"], server_time)
    spool.hold(refused["id"], "HTTP 422: ahead of the server's clock")
    assert [e["id"] for e in spool.pending()] == [local["id"]]
    spool.close()
    again = ScaleSpool(path, session_id=3)
    assert again.pending() == [{**local, "occurred_at": server_time.isoformat()}]
    assert again.unstamped() == [] and again.clock_of(local["id"]) == "server"
    assert again.held() == [(refused, "HTTP 422: ahead of the server's clock")]
    assert len(again) == 1  # held events are not pending: never posted again
    again.settle([(refused["id"], "discarded", "by alice")])
    again.close()
    last = ScaleSpool(path, session_id=3)
    assert last.held() == [] and len(last) == 1
    with pytest.raises(ValueError, match="not a locally stamped"):
        last.restamp(local["id"], AT)
    last.close()

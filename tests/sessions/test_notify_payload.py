"""Across workers a NOTIFY carries the new entries when they fit, so the listening worker's
streams take them without reading the log; when they do not fit, it carries only ids."""

from __future__ import annotations

import json

from app.sessions.hub import sent
from app.sessions.notify import PAYLOAD, payload, received


def entry(seq: int, note: str = "") -> dict:
    return {"seq": seq, "type": "note", "data": {"text": f"line one\nline two {note}"}}


def test_a_notification_carries_the_entries_as_the_streams_send_them():
    entries = [sent(entry(4)), sent(entry(5))]
    session_id, seq, got = received(payload(12, 5, entries))
    assert (session_id, seq) == (12, 5)
    assert got == entries  # the same text a stream sends, newlines in the data and all
    assert [json.loads(e.data)["data"]["text"] for e in got] == ["line one\nline two "] * 2


def test_entries_too_big_for_a_notification_leave_only_the_ids_and_the_log_is_read():
    big = [sent(entry(9, "x" * PAYLOAD))]
    text = payload(12, 9, big)
    assert len(text.encode()) < 8000
    assert received(text) == (12, 9, [])


def test_a_notification_that_is_not_a_sessions_is_ignored():
    assert received("hello") is None
    assert received("") is None


def test_a_notification_no_stream_here_lacks_is_not_read():
    entries = [sent(entry(4)), sent(entry(5))]
    text = payload(12, 5, entries)
    asked = []
    assert received(text, lambda session_id, seq: asked.append((session_id, seq)) or False) is None
    assert asked == [(12, 5)]  # asked from the head alone
    assert received(text, lambda session_id, seq: True) == (12, 5, entries)

"""Several dashboards on one session: each entry is encoded once, and every stream sends it
byte for byte the same."""

from __future__ import annotations

import json
import time

from test_session_events import read_stream

from app.sessions import hub


def raw_until(lines, seq: int, deadline: float) -> list[str]:
    """The stream's lines up to the blank line that ends the event ``seq``, less pings."""
    got: list[str] = []
    ping = False
    for line in lines:
        assert time.monotonic() < deadline, f"the stream stopped at {got[-4:]}"
        if line.startswith(":") or (ping and line == ""):  # pings come on each one's clock
            ping = line != ""
            continue
        ping = False
        got.append(line)
        if line == "" and f"id: {seq}" in got[-5:]:
            return got
    raise AssertionError(f"the stream ended after {got[-4:]}")


def test_an_entry_is_encoded_once_and_sent_alike_to_every_stream(running, monkeypatch):
    s = running
    encoded: list[str] = []

    class Counted(hub.ServerSentEvent):
        def encode(self) -> bytes:
            encoded.append(self.id)
            return super().encode()

    monkeypatch.setattr(hub, "ServerSentEvent", Counted)
    last = s.events()[-1]["seq"]
    deadline = time.monotonic() + 20
    with (
        s.client.stream("GET", s.url("/stream"), headers=s.clinician) as first,
        s.client.stream("GET", s.url("/stream"), headers=s.clinician) as second,
    ):
        streams = [first.iter_lines(), second.iter_lines()]
        for lines in streams:  # each reads its own way to the present
            read_stream(lines, last, deadline)
        encoded.clear()
        s.exercises(s.event("e1", 3), s.event("e2", 6))
        s.exercises(s.event("e3", 9))
        log = s.events(after=last)
        sent = [raw_until(lines, log[-1]["seq"], deadline) for lines in streams]
    assert sent[0] == sent[1]
    data = [json.loads(line[len("data: ") :]) for line in sent[0] if line.startswith("data: ")]
    assert data == log
    assert sorted(encoded, key=int) == [str(e["seq"]) for e in log]  # once an entry

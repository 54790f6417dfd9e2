"""An open event stream ends when its sign-in does."""

from __future__ import annotations

import time

from test_session_events import read_stream


def test_the_stream_closes_after_sign_out_and_sends_nothing_more(running):
    s = running
    s.exercises(s.event("e1", 3))
    last = s.events()[-1]["seq"]
    with s.client.stream("GET", s.url("/stream"), headers=s.clinician) as response:
        lines = response.iter_lines()
        read_stream(lines, last, time.monotonic() + 10)
        assert s.client.post("/api/auth/logout", headers=s.clinician).status_code == 204
        s.exercises(s.event("e2", 6))
        after, deadline = [], time.monotonic() + 5
        for line in lines:  # ends when the server closes the stream (or at a ping, 15 s)
            after += [line] if line.startswith("id:") else []
            if time.monotonic() > deadline:
                break
    assert after == []

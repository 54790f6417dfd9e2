"""An open event stream ends when its sign-in does: at once after a sign-out on this worker,
within the re-check period after one elsewhere."""

from __future__ import annotations

import time

from sqlalchemy import delete
from sqlalchemy.orm import Session
from test_session_events import read_stream

from app.accounts.models import AccessToken
from app.accounts.service import token_hash
from app.sessions.hub import RECHECK_SECONDS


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


def test_an_idle_stream_ends_within_the_re_check_period_of_a_sign_out_on_another_worker(
    running, app
):
    # Another worker's sign-out: the token's row goes, and nothing in this worker hears of it.
    s = running
    last = s.events()[-1]["seq"]
    token = s.clinician["Authorization"].removeprefix("Bearer ")
    with s.client.stream("GET", s.url("/stream"), headers=s.clinician) as response:
        lines = response.iter_lines()
        read_stream(lines, last, time.monotonic() + 10)
        with Session(app.state.engine) as db, db.begin():
            db.execute(delete(AccessToken).where(AccessToken.token_hash == token_hash(token)))
        # Nothing more is sent; the server closes the stream within a period (RECHECK_SECONDS),
        # long before its first ping (15 s) would let this loop see the deadline.
        ended, deadline = True, time.monotonic() + 5 * RECHECK_SECONDS
        for _line in lines:
            if time.monotonic() > deadline:
                ended = False
                break
    assert ended

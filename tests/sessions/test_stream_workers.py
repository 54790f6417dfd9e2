"""Streams across workers on PostgreSQL: a dashboard on one worker gets, once each and in
order, every entry that requests to another worker appended (LISTEN/NOTIFY wakes it)."""

from __future__ import annotations

import json
import threading
from datetime import UTC, datetime, timedelta

import httpx
import pytest
from servers import add_clinician, serve_in_processes, sign_in, start_session
from workers import sse_messages

T0 = datetime(2026, 1, 5, 10, 0, tzinfo=UTC)
EVENTS = 40


def stream_until(url: str, headers: dict, last_seq: list[int], received: list[dict]) -> None:
    """Read the stream into ``received`` until it has sent seq ``last_seq[0]`` (set later)."""
    with (
        httpx.Client(timeout=httpx.Timeout(60, read=60)) as client,
        client.stream("GET", url, headers=headers) as response,
    ):
        assert response.status_code == 200
        for message in sse_messages(response.iter_lines()):
            received.append(message)
            if last_seq and int(message["id"]) >= last_seq[0]:
                return


def event(n: int) -> dict:
    return {"id": f"e{n}", "occurred_at": (T0 + timedelta(seconds=1 + n)).isoformat(), "count": 1}


def test_a_stream_on_one_worker_gets_every_entry_appended_on_the_other(database_url, tmp_path):
    if not database_url.startswith("postgresql"):
        pytest.skip("LISTEN/NOTIFY is PostgreSQL's")
    add_clinician(database_url)
    with (
        serve_in_processes(database_url, tmp_path, count=2) as (watched, posted),
        httpx.Client(base_url=posted, timeout=60) as client,
    ):
        clinician = sign_in(client)
        session_id, scale = start_session(client, clinician, at=T0.isoformat())
        received: list[dict] = []
        last_seq: list[int] = []
        reader = threading.Thread(
            target=stream_until,
            args=(f"{watched}/api/sessions/{session_id}/stream", clinician, last_seq, received),
        )
        reader.start()
        try:
            for n in range(EVENTS):
                body = {"events": [event(n)]}
                answer = client.post(
                    f"/api/sessions/{session_id}/exercise-events", headers=scale, json=body
                )
                assert answer.status_code == 200, answer.text
            # Spools after an outage, each one append: one too big for a NOTIFY's payload (the
            # other worker's stream reads the log), one that fits.
            for first, size in ((EVENTS, 50), (EVENTS + 50, 3)):
                body = {"events": [event(n) for n in range(first, first + size)]}
                answer = client.post(
                    f"/api/sessions/{session_id}/exercise-events", headers=scale, json=body
                )
                assert answer.status_code == 200, answer.text
            seq = client.get(f"/api/sessions/{session_id}", headers=clinician).json()["last_seq"]
            # One entry more, so that the stream has something to end on whenever it got here.
            last_seq.append(seq + 1)
            note = client.post(
                f"/api/sessions/{session_id}/notes", headers=clinician, json={"text": "end"}
            )
            assert note.status_code == 201, note.text
            log = client.get(
                f"/api/sessions/{session_id}/events", headers=clinician, params={"limit": 5000}
            ).json()
        finally:
            reader.join(timeout=60)
        assert not reader.is_alive(), f"the stream stopped at {received[-1:]}"
        assert [int(e["id"]) for e in received] == [e["seq"] for e in log]
        assert [json.loads(e["data"]) for e in received] == log
        counted = [e for e in log if e["type"] == "exercise_counted"]
        assert len(counted) == EVENTS + 53 and log[-1]["type"] == "note"

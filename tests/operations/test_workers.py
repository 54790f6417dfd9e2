"""Several workers on one PostgreSQL database (``attune serve --workers 4``): a stream on one
worker gets, once each and in order, every entry that the other workers appended, and when
its worker is killed mid-stream it reconnects to another and catches up without a gap."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from itertools import cycle

import httpx
import pytest
from servers import add_clinician, sign_in, start_session
from workers import Connections, Follower, Served, attune_serve, wait_for

from app.migrate import upgrade

T0 = datetime(2026, 1, 5, 10, 0, tzinfo=UTC)
WAIT = 90.0  # generous: the machine may be loaded


@pytest.fixture(scope="module")
def served(own_postgres_database, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    """Four workers on a database of this module's own (no other test truncates it meanwhile)."""
    with own_postgres_database("_workers") as url:
        upgrade(url)
        add_clinician(url)
        with attune_serve(url, tmp_path_factory.mktemp("workers"), workers=4) as server:
            yield server


def post_exercise(client: httpx.Client, session_id: int, scale: dict, n: int) -> httpx.Response:
    """One pencil, sent again on a broken connection as the bridge does (same id: counted once)."""
    at = (T0 + timedelta(seconds=1 + n)).isoformat()
    body = {"events": [{"id": f"e{n}", "occurred_at": at, "count": 1}]}
    for _ in range(5):
        try:
            answer = client.post(
                f"/api/sessions/{session_id}/exercise-events", headers=scale, json=body
            )
        except httpx.TransportError:
            continue
        assert answer.status_code == 200, answer.text
        return answer
    pytest.fail(f"event e{n} was never answered")


def follow(served: Served, session_id: int, clinician: dict) -> tuple[Follower, int]:
    """A stream of the session, and the worker serving it."""
    follower = Follower(f"{served.url}/api/sessions/{session_id}/stream", clinician)
    follower.start()
    wait_for(lambda: follower.client_ports, WAIT, "the stream to connect")
    worker = served.worker_of(follower.client_ports[0])
    assert worker is not None, "no worker holds the stream's connection"
    return follower, worker


def finish(client: httpx.Client, follower: Follower, session_id: int, clinician: dict) -> list:
    """A last entry for the stream to end on; the log as the server has it."""
    seq = client.get(f"/api/sessions/{session_id}", headers=clinician).json()["last_seq"]
    follower.until = seq + 1
    note = client.post(f"/api/sessions/{session_id}/notes", headers=clinician, json={"text": "end"})
    assert note.status_code == 201, note.text
    follower.join(timeout=WAIT)
    follower.stopping.set()
    assert not follower.is_alive(), f"the stream stopped at {follower.received[-1:]}"
    return client.get(
        f"/api/sessions/{session_id}/events", headers=clinician, params={"limit": 5000}
    ).json()


def test_a_stream_on_one_of_four_workers_gets_every_entry_the_three_others_appended(served):
    with Connections(served) as connections:
        workers = connections.every_worker()
        client = connections.to(workers[0])
        clinician = sign_in(client)
        session_id, scale = start_session(client, clinician, at=T0.isoformat(), code="P-4W")
        follower, watched = follow(served, session_id, clinician)
        others = [worker for worker in workers if worker != watched]
        assert len(others) == 3
        answered_by = []
        # Round robin over the three others, each post on a connection its worker holds.
        for n, worker in zip(range(30), cycle(others), strict=False):
            answer = post_exercise(connections.to(worker), session_id, scale, n)
            answered_by.append(served.worker_of_response(answer))
        log = finish(connections.to(others[0]), follower, session_id, clinician)
    assert set(answered_by) >= set(others)
    assert [int(e["id"]) for e in follower.received] == [e["seq"] for e in log]
    assert follower.entries() == log
    assert sum(e["type"] == "exercise_counted" for e in log) == 30


def test_a_stream_whose_worker_is_killed_reconnects_to_another_and_misses_nothing(served):
    with Connections(served) as connections:
        workers = connections.every_worker()
        client = connections.to(workers[0])
        clinician = sign_in(client)
        session_id, scale = start_session(client, clinician, at=T0.isoformat(), code="P-KW")
        follower, watched = follow(served, session_id, clinician)
        others = cycle([worker for worker in workers if worker != watched])
        for n in range(15):
            post_exercise(connections.to(next(others)), session_id, scale, n)
        wait_for(
            lambda: sum(e["event"] == "exercise_counted" for e in follower.received) >= 5,
            WAIT,
            "the stream to deliver some of the pencils",
        )
        os.kill(watched, signal.SIGKILL)
        for n in range(15, 30):
            post_exercise(connections.to(next(others)), session_id, scale, n)
        wait_for(
            lambda: len(follower.client_ports) >= 2 and served.worker_of(follower.client_ports[-1]),
            WAIT,
            "the stream to reconnect",
        )
        again = served.worker_of(follower.client_ports[-1])
        log = finish(connections.to(next(others)), follower, session_id, clinician)
    assert again is not None and again != watched
    # Every entry once, in order, the ones appended while it reconnected included.
    assert [int(e["id"]) for e in follower.received] == [e["seq"] for e in log]
    assert follower.entries() == log
    assert sum(e["type"] == "exercise_counted" for e in log) == 30

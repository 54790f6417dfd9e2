"""Concurrent requests on one session, over real HTTP: every exercise counted exactly once,
no window closed twice or skipped, a gap-free log that replays to the stored state.

Servers run for real: uvicorn in a thread of this process, or two uvicorn processes on the
same database. Threads start their requests together at a barrier; time is simulated, so the
windows a test crosses are chosen by the timestamps it sends, not by waiting.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime, timedelta
from typing import Any, TypeVar

import httpx
import pytest
from servers import add_clinician, serve_in_processes, serve_in_thread, sign_in, start_session
from sqlalchemy import select

from app.db import make_engine
from app.main import create_app
from app.sessions.models import SessionEvent

T = TypeVar("T")
T0 = datetime(2026, 1, 5, 10, 0, tzinfo=UTC)
WINDOW = 30


def at(seconds: float) -> str:
    """Session time ``seconds`` after the start, as the scale sends it."""
    return (T0 + timedelta(seconds=seconds)).isoformat()


def event(key: str, seconds: float, count: int = 1) -> dict[str, Any]:
    return {"id": key, "occurred_at": at(seconds), "count": count, "weight_grams": 6.1 * count}


# --- threads -----------------------------------------------------------------------------


def in_parallel(n: int, work: Callable[[int, threading.Barrier], T]) -> list[T]:
    """Run ``work(i, barrier)`` in ``n`` threads at once; the first real error is raised."""
    barrier = threading.Barrier(n, timeout=60)

    def run(i: int) -> T:
        try:
            return work(i, barrier)
        except BaseException:
            barrier.abort()  # the others stop waiting for this thread
            raise

    with ThreadPoolExecutor(max_workers=n) as pool:
        futures = [pool.submit(run, i) for i in range(n)]
        errors = [f.exception() for f in futures]
    failed = [e for e in errors if e is not None]
    if failed:
        real = [e for e in failed if not isinstance(e, threading.BrokenBarrierError)]
        raise (real or failed)[0]
    return [f.result() for f in futures]


# --- a running session -------------------------------------------------------------------


def running_session(client: httpx.Client, clinician: dict[str, str]) -> tuple[int, dict]:
    """A started simulated session; returns its id and the scale's headers."""
    settings = {"seed": 3, "window_seconds": WINDOW, "session_minutes": 15}
    return start_session(client, clinician, at=at(0), learner="pgrl", settings=settings)


def post_events(
    client: httpx.Client, session_id: int, scale: dict[str, str], events: list[dict]
) -> httpx.Response:
    return client.post(
        f"/api/sessions/{session_id}/exercise-events", headers=scale, json={"events": events}
    )


def statuses(response: httpx.Response) -> dict[str, str]:
    assert response.status_code == 200, response.text
    return {r["id"]: r["status"] for r in response.json()["results"]}


def checked_log(client: httpx.Client, clinician: dict, session_id: int) -> list[dict]:
    """The session's log, after checking it is numbered 1..N and replays consistently."""
    response = client.get(
        f"/api/sessions/{session_id}/events", headers=clinician, params={"limit": 5000}
    )
    assert response.status_code == 200, response.text
    log = response.json()
    assert [e["seq"] for e in log] == list(range(1, len(log) + 1))
    session = client.get(f"/api/sessions/{session_id}", headers=clinician).json()
    assert session["last_seq"] == len(log)
    verify = client.get(f"/api/sessions/{session_id}/verify", headers=clinician).json()
    assert verify == {"entries": len(log), "consistent": True, "mismatches": []}
    return log


def counted_keys(database_url: str, session_id: int) -> list[str | None]:
    """The idempotency keys of the exercise_counted entries, as stored, in log order."""
    engine = make_engine(database_url)
    try:
        with engine.connect() as connection:
            return list(
                connection.scalars(
                    select(SessionEvent.idempotency_key)
                    .where(
                        SessionEvent.session_id == session_id,
                        SessionEvent.type == "exercise_counted",
                    )
                    .order_by(SessionEvent.seq)
                )
            )
    finally:
        engine.dispose()


def check_counted(log: list[dict], database_url: str, session_id: int, keys: set[str]) -> None:
    """Each of ``keys`` counted exactly once, nothing else, with running totals 1..N."""
    stored = counted_keys(database_url, session_id)
    assert Counter(stored) == Counter(keys), "an event was lost or counted twice"
    running = 0
    for data in (e["data"] for e in log if e["type"] == "exercise_counted"):
        running += data["count"]
        assert data["exercise_total"] == running, "two requests counted from a stale total"


@pytest.fixture
def served(settings, database_url) -> Iterator[tuple[str, str]]:
    """An app on a real port, with clinician alice; yields its URL and the database's."""
    app = create_app(settings)
    add_clinician(database_url)
    with serve_in_thread(app) as base_url:
        yield base_url, database_url


# --- the tests ---------------------------------------------------------------------------


def test_simultaneous_events_are_each_counted_once(served):
    base_url, database_url = served
    threads, requests, per_request = 8, 4, 2
    with httpx.Client(base_url=base_url, timeout=60) as client:
        clinician = sign_in(client)
        session_id, scale = running_session(client, clinician)

        def scale_thread(i: int, barrier: threading.Barrier) -> list[dict[str, str]]:
            with httpx.Client(base_url=base_url, timeout=60) as own:
                barrier.wait()
                return [
                    statuses(
                        post_events(
                            own,
                            session_id,
                            scale,
                            [event(f"t{i}-r{r}-e{e}", 5) for e in range(per_request)],
                        )
                    )
                    for r in range(requests)
                ]

        results = [s for thread in in_parallel(threads, scale_thread) for s in thread]

        sent = {f"t{i}-r{r}-e{e}" for i in range(threads) for r in range(requests)
                for e in range(per_request)}  # fmt: skip
        assert [status for s in results for status in s.values()] == ["accepted"] * len(sent)
        assert {key for s in results for key in s} == sent
        session = client.get(f"/api/sessions/{session_id}", headers=clinician).json()
        assert session["exercise_total"] == len(sent)
        assert session["windows"] == []
        assert session["window"]["exercises"] == len(sent)
        log = checked_log(client, clinician, session_id)
        check_counted(log, database_url, session_id, sent)
        assert [e["type"] for e in log] == (
            ["created", "started", "behaviour_changed"] + ["exercise_counted"] * len(sent)
        )


def test_concurrent_retries_count_each_event_once(served):
    base_url, database_url = served
    threads, keys = 6, [f"e{n}" for n in range(12)]
    with httpx.Client(base_url=base_url, timeout=60) as client:
        clinician = sign_in(client)
        session_id, scale = running_session(client, clinician)
        # The same bodies from every thread (a retry must repeat the event exactly); each
        # thread sends them in its own order and batches, twice, so retries overlap.
        bodies = {key: event(key, 7, count=1 + n % 3) for n, key in enumerate(keys)}

        def retrying_thread(i: int, barrier: threading.Barrier) -> list[tuple[str, str]]:
            order = keys[i:] + keys[:i] if i % 2 else list(reversed(keys[i:] + keys[:i]))
            batches = [order[n : n + 1 + i % 4] for n in range(0, len(order), 1 + i % 4)]
            seen = []
            with httpx.Client(base_url=base_url, timeout=60) as own:
                barrier.wait()
                for _attempt in range(2):
                    for batch in batches:
                        response = post_events(own, session_id, scale, [bodies[k] for k in batch])
                        seen.extend(statuses(response).items())
            return seen

        results = [r for thread in in_parallel(threads, retrying_thread) for r in thread]

        by_key = {key: Counter(s for k, s in results if k == key) for key in keys}
        for key, counts in by_key.items():
            assert counts == Counter({"accepted": 1, "duplicate": 2 * threads - 1}), key
        session = client.get(f"/api/sessions/{session_id}", headers=clinician).json()
        assert session["exercise_total"] == sum(b["count"] for b in bodies.values())
        log = checked_log(client, clinician, session_id)
        check_counted(log, database_url, session_id, set(keys))


def check_windows(log: list[dict], session: dict, closed: int) -> None:
    """Windows 0..closed-1 closed once each, in order, holding the exercises counted in them;
    closed and running windows together hold every exercise."""
    window_closed = [e["data"] for e in log if e["type"] == "window_closed"]
    assert [w["index"] for w in window_closed] == list(range(closed))
    per_window = Counter()
    for e in log:
        if e["type"] == "exercise_counted":
            per_window[e["data"]["window"]] += e["data"]["count"]
    assert [w["exercises"] for w in window_closed] == [per_window[n] for n in range(closed)]
    assert [w["index"] for w in session["windows"]] == list(range(closed))
    assert [w["exercises"] for w in session["windows"]] == [per_window[n] for n in range(closed)]
    assert session["window"]["index"] == closed
    assert session["window"]["exercises"] == per_window[closed]
    assert set(per_window) <= set(range(closed + 1))
    total = sum(w["exercises"] for w in session["windows"]) + session["window"]["exercises"]
    assert total == session["exercise_total"]


def test_clock_calls_and_events_crossing_windows_close_each_window_once(served):
    """Round r: every thread sends time 30 r + 1 s at once, so each of them may be the one
    that closes window r - 1; the clock call and the events do not go back in time."""
    base_url, database_url = served
    scales, rounds = 4, 6
    with httpx.Client(base_url=base_url, timeout=60) as client:
        clinician = sign_in(client)
        session_id, scale = running_session(client, clinician)

        def worker(i: int, barrier: threading.Barrier) -> list[dict[str, str]]:
            results = []
            with httpx.Client(base_url=base_url, timeout=60) as own:
                for r in range(rounds + 1):
                    barrier.wait()
                    now = WINDOW * r + 1
                    if i == scales:  # the clinician's thread
                        response = own.post(
                            f"/api/sessions/{session_id}/clock",
                            headers=clinician,
                            json={"now": at(now)},
                        )
                        assert response.status_code == 200, response.text
                        assert response.json()["window"]["index"] == r
                        continue
                    batch = [event(f"s{i}-r{r}-e{e}", now, count=1 + i) for e in range(2)]
                    results.append(statuses(post_events(own, session_id, scale, batch)))
            return results

        results = [s for thread in in_parallel(scales + 1, worker) for s in thread]

        sent = {f"s{i}-r{r}-e{e}" for i in range(scales) for r in range(rounds + 1)
                for e in range(2)}  # fmt: skip
        assert {k: s for r in results for k, s in r.items()} == dict.fromkeys(sent, "accepted")
        session = client.get(f"/api/sessions/{session_id}", headers=clinician).json()
        assert session["exercise_total"] == 2 * (rounds + 1) * sum(range(1, scales + 1))
        log = checked_log(client, clinician, session_id)
        check_windows(log, session, closed=rounds)
        check_counted(log, database_url, session_id, sent)


def test_racing_clock_and_events_lose_nothing_they_accepted(served):
    """No barrier between rounds: the clock and the scales race ahead of each other, so
    some batches come in behind the clock (409, nothing of them counted)."""
    base_url, database_url = served
    scales, rounds = 3, 6
    with httpx.Client(base_url=base_url, timeout=60) as client:
        clinician = sign_in(client)
        session_id, scale = running_session(client, clinician)

        def worker(i: int, barrier: threading.Barrier) -> tuple[set[str], set[str]]:
            accepted, refused = set(), set()
            with httpx.Client(base_url=base_url, timeout=60) as own:
                barrier.wait()
                for r in range(rounds):
                    if i == scales:
                        response = own.post(
                            f"/api/sessions/{session_id}/clock",
                            headers=clinician,
                            json={"now": at(WINDOW * r + 15)},
                        )
                        assert response.status_code in (200, 409), response.text
                        continue
                    keys = [f"s{i}-r{r}-e{e}" for e in range(2)]
                    batch = [event(k, WINDOW * r + 10 + 2 * i + e) for e, k in enumerate(keys)]
                    response = post_events(own, session_id, scale, batch)
                    if response.status_code == 409:
                        assert "time cannot go backwards" in response.json()["detail"]
                        refused.update(keys)
                    else:
                        assert set(statuses(response).values()) == {"accepted"}
                        accepted.update(keys)
            return accepted, refused

        outcomes = in_parallel(scales + 1, worker)
        accepted = set().union(*(a for a, _ in outcomes))
        refused = set().union(*(r for _, r in outcomes))
        assert len(accepted) + len(refused) == 2 * scales * rounds
        last = client.post(
            f"/api/sessions/{session_id}/clock",
            headers=clinician,
            json={"now": at(WINDOW * rounds)},
        )
        assert last.status_code == 200, last.text

        session = client.get(f"/api/sessions/{session_id}", headers=clinician).json()
        assert session["exercise_total"] == len(accepted)
        log = checked_log(client, clinician, session_id)
        check_windows(log, session, closed=rounds)
        check_counted(log, database_url, session_id, accepted)


def test_two_server_processes_on_one_database_count_each_event_once(database_url, tmp_path):
    """Pairs of threads send the same batches at once, one to each process, then retry them
    on the other: each event counted once and each window closed once, whichever process
    took them."""
    add_clinician(database_url)
    pairs, rounds, per_batch = 3, 5, 2
    with (
        serve_in_processes(database_url, tmp_path, count=2) as urls,
        httpx.Client(base_url=urls[0], timeout=60) as client,
    ):
        clinician = sign_in(client)
        session_id, scale = running_session(client, clinician)

        def worker(i: int, barrier: threading.Barrier) -> list[tuple[str, str]]:
            pair, seen = i // 2, []
            with (
                httpx.Client(base_url=urls[0], timeout=60) as first,
                httpx.Client(base_url=urls[1], timeout=60) as second,
            ):
                servers = [first, second]
                for r in range(rounds):
                    # Round r's events close window r - 1: either process may be the one.
                    batch = [event(f"p{pair}-r{r}-e{e}", WINDOW * r + 1) for e in range(per_batch)]
                    barrier.wait()
                    for attempt in range(2):
                        own = servers[(i + r + attempt) % 2]
                        response = post_events(own, session_id, scale, batch)
                        seen.extend(statuses(response).items())
            return seen

        results = [r for thread in in_parallel(2 * pairs, worker) for r in thread]

        sent = {f"p{p}-r{r}-e{e}" for p in range(pairs) for r in range(rounds)
                for e in range(per_batch)}  # fmt: skip
        for key in sent:
            assert Counter(s for k, s in results if k == key) == Counter(
                {"accepted": 1, "duplicate": 3}
            ), key
        for url in urls:  # both processes see the same session
            with httpx.Client(base_url=url, timeout=60) as reader:
                session = reader.get(f"/api/sessions/{session_id}", headers=clinician)
                assert session.json()["exercise_total"] == len(sent)
        log = checked_log(client, clinician, session_id)
        check_counted(log, database_url, session_id, sent)

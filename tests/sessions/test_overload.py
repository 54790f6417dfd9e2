"""A burst far past the server's threads: every request answered (200, or 503 with
Retry-After), the health check answers meanwhile, and each accepted event is counted once.

Bridges that come back after an outage send such a burst; before issue 11 it deadlocked the
server (the transactions' owners queued for the threads their waiters held).
"""

from __future__ import annotations

import asyncio
import contextlib
import sqlite3
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime, timedelta

import httpx
import pytest
from fastapi import FastAPI
from servers import add_clinician, serve_in_processes, serve_in_thread, sign_in, start_session
from sqlalchemy import Engine, event, select
from sqlalchemy.engine import make_url

from app.db import make_engine
from app.main import create_app
from app.sessions.models import SessionEvent

T0 = datetime(2026, 1, 5, 10, 0, tzinfo=UTC)
SESSIONS, EVENTS_EACH = 10, 20  # 200 requests at once; uvicorn's thread pool has 40 threads


def started_sessions(client: httpx.Client, clinician: dict, count: int) -> dict[int, dict]:
    """``count`` started simulated sessions: {session id: the scale's headers}."""
    return dict(
        start_session(client, clinician, at=T0.isoformat(), code=f"P-{n}") for n in range(count)
    )


def one_event(session_id: int, n: int) -> dict:
    # One time for all: a simulated session refuses events that go back in time.
    at = T0 + timedelta(seconds=5)
    return {"id": f"s{session_id}-e{n}", "occurred_at": at.isoformat(), "count": 1}


async def burst(base_url: str, scales: dict[int, dict]) -> tuple[list, httpx.Response]:
    """Every event in its own POST, all at once; a health check once they are in flight."""
    limits = httpx.Limits(max_connections=None, max_keepalive_connections=None)
    async with httpx.AsyncClient(base_url=base_url, timeout=60, limits=limits) as client:

        async def post(session_id: int, n: int):
            body = {"events": [one_event(session_id, n)]}
            url = f"/api/sessions/{session_id}/exercise-events"
            response = await client.post(url, headers=scales[session_id], json=body)
            return session_id, n, response

        posts = [
            asyncio.create_task(post(session_id, n))
            for session_id in scales
            for n in range(EVENTS_EACH)
        ]
        await asyncio.sleep(0.2)
        health = await client.get("/api/health", timeout=20)
        return await asyncio.gather(*posts), health


def counted(database_url: str) -> Counter:
    engine = make_engine(database_url)
    try:
        with engine.connect() as connection:
            keys = connection.scalars(
                select(SessionEvent.idempotency_key).where(SessionEvent.type == "exercise_counted")
            )
            return Counter(keys)
    finally:
        engine.dispose()


def test_a_burst_past_the_thread_pool_is_answered_and_counted_once(database_url, tmp_path):
    add_clinician(database_url)
    with (
        serve_in_processes(database_url, tmp_path, count=1) as (base_url,),
        httpx.Client(base_url=base_url, timeout=60) as client,
    ):
        clinician = sign_in(client)
        scales = started_sessions(client, clinician, SESSIONS)
        # A thread of its own: a browser test's Playwright may hold this process's event loop.
        with ThreadPoolExecutor(1) as thread:
            answers, health = thread.submit(asyncio.run, burst(base_url, scales)).result()

        assert health.status_code == 200, health.text
        by_status = Counter(response.status_code for _, _, response in answers)
        assert set(by_status) <= {200, 503}, by_status
        accepted = set()
        for session_id, n, response in answers:
            if response.status_code == 503:
                assert response.headers["Retry-After"].isdigit()
                continue
            [result] = response.json()["results"]
            assert (result["id"], result["status"]) == (one_event(session_id, n)["id"], "accepted")
            accepted.add(result["id"])
        assert counted(database_url) == Counter(accepted), "an answer and the log disagree"

        # The bridges send what got a 503 again: then everything is counted, once.
        for session_id, n, response in answers:
            if response.status_code == 503:
                again = client.post(
                    f"/api/sessions/{session_id}/exercise-events",
                    headers=scales[session_id],
                    json={"events": [one_event(session_id, n)]},
                )
                assert again.status_code == 200, again.text
        every = {one_event(s, n)["id"] for s in scales for n in range(EVENTS_EACH)}
        assert counted(database_url) == Counter(every)
        for session_id in scales:
            session = client.get(f"/api/sessions/{session_id}", headers=clinician).json()
            assert session["exercise_total"] == EVENTS_EACH
            verify = client.get(f"/api/sessions/{session_id}/verify", headers=clinician)
            assert verify.json()["consistent"] is True


def only_on(backend: str, database_url: str) -> str:
    if not database_url.startswith(backend):
        pytest.skip(f"a fault only {backend} has")
    return database_url


@contextlib.contextmanager
def one_session_served(
    database_url: str, settings
) -> Iterator[tuple[FastAPI, httpx.Client, dict, int, dict]]:
    """A server in a thread with one started session: app, client, clinician, id, scale."""
    app = create_app(settings)
    add_clinician(database_url)
    with serve_in_thread(app) as base_url, httpx.Client(base_url=base_url, timeout=30) as client:
        clinician = sign_in(client)
        [(session_id, scale)] = started_sessions(client, clinician, 1).items()
        yield app, client, clinician, session_id, scale


def postgres_admin(database_url: str) -> tuple[Engine, str]:
    """An engine on the server's maintenance database, and the run's own database's name."""
    url = make_url(database_url)
    return make_engine(url.set(database="postgres")), url.database


def test_a_locked_database_answers_503_with_retry_after_and_stores_nothing(database_url, settings):
    sqlite_only = only_on("sqlite", database_url)
    settings.database_lock_timeout_seconds = 0.3
    with one_session_served(sqlite_only, settings) as (_app, client, _clinician, session_id, scale):
        body = {"events": [one_event(session_id, 0)]}
        url = f"/api/sessions/{session_id}/exercise-events"
        # Another program (a backup, a migration) holds the write lock.
        holder = sqlite3.connect(make_url(sqlite_only).database, isolation_level=None)
        try:
            holder.execute("BEGIN IMMEDIATE")
            response = client.post(url, headers=scale, json=body)
            assert response.status_code == 503, response.text
            assert response.headers["Retry-After"] == "1"
            assert "try again" in response.json()["detail"]
        finally:
            holder.execute("ROLLBACK")
            holder.close()
        assert counted(sqlite_only) == Counter()
        retried = client.post(url, headers=scale, json=body)
        assert retried.json()["results"][0]["status"] == "accepted"


def test_an_unreachable_database_answers_503_with_retry_after(database_url, settings):
    postgres_only = only_on("postgresql", database_url)
    admin, name = postgres_admin(postgres_only)
    served = one_session_served(postgres_only, settings)
    with served as (_app, client, _clinician, session_id, scale):
        url = f"/api/sessions/{session_id}/exercise-events"
        body = {"events": [one_event(session_id, 0)]}
        try:
            # The run's own database refuses connections, and its open ones are cut.
            with admin.connect() as connection:
                connection.exec_driver_sql(f'ALTER DATABASE "{name}" ALLOW_CONNECTIONS false')
                connection.exec_driver_sql(
                    "SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                    f"WHERE datname = '{name}' AND pid <> pg_backend_pid()"
                )
                connection.commit()
            response = client.post(url, headers=scale, json=body)
            assert response.status_code == 503, response.text
            assert response.headers["Retry-After"] == "1"
            assert client.get("/api/health").status_code == 503
        finally:
            with admin.connect() as connection:
                connection.exec_driver_sql(f'ALTER DATABASE "{name}" ALLOW_CONNECTIONS true')
                connection.commit()
            admin.dispose()
        retried = client.post(url, headers=scale, json=body)
        assert retried.json()["results"][0]["status"] == "accepted"


def test_connections_the_database_cut_cost_at_most_one_503_and_lose_nothing(database_url, settings):
    postgres_only = only_on("postgresql", database_url)
    admin, name = postgres_admin(postgres_only)
    served = one_session_served(postgres_only, settings)
    with served as (app, client, _clinician, session_id, scale):
        url = f"/api/sessions/{session_id}/exercise-events"

        def post(n: int) -> httpx.Response:
            return client.post(url, headers=scale, json={"events": [one_event(session_id, n)]})

        # Posts at once leave several connections in the pool, each handed out in turn.
        with ThreadPoolExecutor(6) as threads:
            assert {r.status_code for r in threads.map(post, range(6))} == {200}
        assert app.state.engine.pool.checkedin() >= 2
        # A restart, a failover, an administrator: every connection the server held is cut.
        with admin.connect() as connection:
            cut = connection.exec_driver_sql(
                "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity "
                f"WHERE datname = '{name}' AND pid <> pg_backend_pid()"
            ).scalar()
        admin.dispose()
        assert cut >= 2
        answers = []
        for n in range(6, 12):  # each event sent until answered, as a bridge does
            answers.append(post(n))
            if answers[-1].status_code == 503:
                assert answers[-1].headers["Retry-After"] == "1", answers[-1].text
                answers.append(post(n))
                assert answers[-1].status_code == 200, answers[-1].text
        assert [r.status_code for r in answers].count(503) <= 1
        assert answers[-1].json()["results"][0]["status"] == "accepted"
    assert counted(postgres_only) == Counter(one_event(session_id, n)["id"] for n in range(12))


def test_a_full_database_answers_503_and_keeps_every_batch_whole(database_url, settings):
    sqlite_only = only_on("sqlite", database_url)
    with one_session_served(sqlite_only, settings) as (app, client, clinician, session_id, scale):
        url = f"/api/sessions/{session_id}/exercise-events"
        engine = app.state.engine
        with engine.connect() as connection:
            pages = connection.exec_driver_sql("PRAGMA page_count").scalar()

        def no_more_pages(dbapi_connection, _record):
            # The disk is full: the file may not grow past what it has now.
            dbapi_connection.execute(f"PRAGMA max_page_count = {pages}")

        event.listen(engine, "connect", no_more_pages)
        engine.dispose()
        try:
            accepted, refused = 0, None
            for batch in range(200):
                events = [
                    {**one_event(session_id, batch * 20 + n), "id": f"b{batch}-{n}-" + "x" * 60}
                    for n in range(20)
                ]
                response = client.post(url, headers=scale, json={"events": events})
                if response.status_code != 200:
                    refused = response, events
                    break
                accepted += len(events)
            assert refused is not None and accepted > 0, "the database never filled up"
            response, events = refused
            assert response.status_code == 503, response.text
            assert response.headers["Retry-After"] == "1"
            assert (
                "full" in response.json()["detail"]
                and "nothing was stored" in response.json()["detail"]
            )
            assert client.get(f"/api/sessions/{session_id}", headers=clinician).status_code == 200
        finally:
            event.remove(engine, "connect", no_more_pages)
            engine.dispose()
        assert sum(counted(sqlite_only).values()) == accepted  # no batch half-written
        retried = client.post(url, headers=scale, json={"events": events})
        assert retried.status_code == 200
        assert {r["status"] for r in retried.json()["results"]} == {"accepted"}
        assert sum(counted(sqlite_only).values()) == accepted + len(events)

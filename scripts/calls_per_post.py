"""Python calls, SQL statements and CPU per device post, server side, in-process.

Deterministic where wall times on a loaded machine are not: worker-thread hops run inline,
so the counts are the server's whole work for a post. Posts exercise events (``--batch N``
a post, as a bridge's spool sends after an outage), scale health reports, or pose samples
(a mitsunaga-proxemics session, one second of 60 Hz frames a post), to a started simulated
session on a new SQLite database, or on a database of its own made beside the PostgreSQL
one ``--database-url`` names (dropped after). ``--profile FILE`` keeps the cProfile stats.
Usage: python scripts/calls_per_post.py [N] [--kind exercise|health|pose] [--batch B]
       [--database-url postgresql+psycopg://...] [--profile FILE]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import cProfile
import json
import os
import pstats
import tempfile
import time
from collections import Counter
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import anyio.to_thread
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, event, text
from sqlalchemy.engine import make_url

from app.accounts import service as accounts
from app.main import create_app
from app.migrate import upgrade
from app.settings import Settings

START = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)


async def _inline(func, *args, **kwargs):
    return func(*args)


def _set_up(client: TestClient, app, protocol: str = "tapus-exp1") -> dict:
    with app.state.sessionmaker() as db, db.begin():
        accounts.create_clinician(
            db, username="alice", password="correct-horse-battery", role="clinician"
        )
    token = client.post(
        "/api/auth/token", data={"username": "alice", "password": "correct-horse-battery"}
    ).json()["access_token"]
    alice = {"Authorization": f"Bearer {token}"}
    patient = client.post("/api/patients", headers=alice, json={"code": "P-0001"}).json()["id"]
    client.post(
        f"/api/patients/{patient}/intake",
        headers=alice,
        json={"instrument": "epi", "scores": {"E": 5, "N": 8, "L": 2}},
    )
    body = {"patient_id": patient, "protocol": protocol, "learner": "pgrl"}
    created = client.post(
        "/api/sessions", headers=alice, json={**body, "clock": "simulated", "settings": {"seed": 7}}
    ).json()
    client.post(
        f"/api/sessions/{created['id']}/start", headers=alice, json={"at": START.isoformat()}
    )
    return created


async def _post(app, path: str, token: str, body: bytes) -> int:
    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": path,
        "raw_path": path.encode(),
        "query_string": b"",
        "root_path": "",
        "headers": [
            (b"host", b"testserver"),
            (b"authorization", f"Bearer {token}".encode()),
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
        ],
        "client": ("127.0.0.1", 1),
        "server": ("testserver", 80),
        "state": {},
    }
    sent = [{"type": "http.request", "body": body, "more_body": False}]
    status = []

    async def receive():
        return sent.pop() if sent else {"type": "http.disconnect"}

    async def send(message):
        if message["type"] == "http.response.start":
            status.append(message["status"])

    await app(scope, receive, send)
    return status[0]


def app_in(tmp: str, url: str | None = None):
    """A fresh app on a migrated database: SQLite in ``tmp`` unless ``url`` is given."""
    url = url or f"sqlite:///{Path(tmp) / 'attune.db'}"
    upgrade(url)
    return create_app(Settings(_env_file=None, database_url=url, data_dir=tmp, cookie_secure=False))


@contextlib.contextmanager
def database_beside(url: str | None) -> Iterator[str | None]:
    """A new empty PostgreSQL database beside ``url``'s, dropped after (None: SQLite)."""
    if url is None:
        yield None
        return
    base = make_url(url)
    name = f"{base.database}_calls_{os.getpid()}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield base.set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def event_body(i: int, batch: int = 1) -> bytes:
    """The i-th post's body: ``batch`` exercises in its half second of the session (whose
    15 minutes must hold the runs' posts)."""
    events = [
        {
            "id": f"e{i}-{k}",
            "occurred_at": (START + timedelta(seconds=1 + (i + k / batch) * 0.5)).isoformat(),
            "count": 1,
        }
        for k in range(batch)
    ]
    return json.dumps({"events": events}).encode()


def health_body(i: int, batch: int = 1) -> bytes:
    """A scale's health report: the same every time but for its reading (no log entry)."""
    return json.dumps({"status": "ok", "last_reading_grams": 10.0 + i % 7}).encode()


def pose_body(i: int, batch: int = 1) -> bytes:
    """Second i of a capture: 60 frames of a person standing 1 m from the robot."""
    frames = [
        {
            "t": (START + timedelta(seconds=i + k / 60)).isoformat(),
            "human": {"x": 0.0, "y": 0.0, "heading": 0.0},
            "robot": {"x": 1000.0, "y": 0.0, "heading": 3.14159},
        }
        for k in range(60)
    ]
    return json.dumps({"batch_id": f"b{i}", "samples": frames}).encode()


# kind: (protocol, path suffix, device token, body)
KINDS = {
    "exercise": ("tapus-exp1", "exercise-events", "scale_token", event_body),
    "health": ("tapus-exp1", "scale-health", "scale_token", health_body),
    "pose": ("mitsunaga-proxemics", "pose-samples", "mocap_token", pose_body),
}


def threads_inline() -> None:
    """Worker-thread hops run inline, so the profile holds the server's whole work."""
    anyio.to_thread.run_sync = _inline  # type: ignore[assignment]
    asyncio.to_thread = _inline  # type: ignore[assignment]


def statements_counted(engine) -> Counter:
    """Statements the engine sends, by their first word (BEGIN, SELECT, INSERT...)."""
    counts: Counter = Counter()

    @event.listens_for(engine, "before_cursor_execute")
    def _count(_conn, _cursor, statement, _params, _context, _many):
        counts[statement.split(None, 1)[0].upper()] += 1

    return counts


def round_trips(stats: pstats.Stats) -> int:
    """psycopg's requests that wait for an answer: statements (also the pool's ping, which
    passes no engine event) and its own BEGIN and COMMIT."""
    counts = {
        name: entry[1]  # calls, primitive or not
        for (file, _line, name), entry in stats.stats.items()  # type: ignore[attr-defined]
        if "psycopg" in file
        and name in ("execute", "executemany", "_exec_command")
        and not file.endswith("_queries.py")
    }
    # cProfile counts a generator at every resumption: _exec_command is entered, sends its
    # command, and is resumed once with the answer.
    return (
        counts.get("execute", 0)
        + counts.get("executemany", 0)
        + counts.get("_exec_command", 0) // 2
    )


def main(posts: int, kind: str, batch: int, url: str | None, profile_to: str | None) -> None:
    protocol, suffix, token_name, body = KINDS[kind]
    with tempfile.TemporaryDirectory() as tmp, database_beside(url) as own:
        app = app_in(tmp, own)
        with TestClient(app) as client:
            created = _set_up(client, app, protocol)
        path, token = f"/api/sessions/{created['id']}/{suffix}", created[token_name]
        threads_inline()
        counts = statements_counted(app.state.engine)
        ok = {"health": 204}.get(kind, 200)

        async def run() -> None:
            # Warm up (the first post builds what every later one reuses); then timed, counted
            # and profiled runs, each on posts of its own (a post sent again is a duplicate).
            assert await _post(app, path, token, body(0, batch)) == ok
            counts.clear()
            # CPU in chunks of ten posts: the best chunk is the least disturbed by other work.
            chunks = []
            for first in range(1, posts + 1, 10):
                cpu = time.thread_time()
                for i in range(first, min(first + 10, posts + 1)):
                    assert await _post(app, path, token, body(i, batch)) == ok
                chunks.append((time.thread_time() - cpu) / (min(first + 10, posts + 1) - first))
            chunks.sort()
            statements = dict(counts)
            # Timed by this thread's CPU: on a busy machine wall time is mostly others' work.
            profile = cProfile.Profile(time.thread_time)
            profile.enable()
            for i in range(posts + 1, 2 * posts + 1):
                assert await _post(app, path, token, body(i, batch)) == ok
            profile.disable()
            stats = pstats.Stats(profile)
            calls = stats.total_calls  # type: ignore[attr-defined]
            if profile_to:
                profile.dump_stats(profile_to)
            where = "PostgreSQL" if own else "SQLite"
            each = f" of {batch} events" if kind == "exercise" else ""
            print(f"{posts} {kind} posts{each} on {where}: {calls / posts:.0f} Python calls a post")
            per = ", ".join(f"{k} {v / posts:g}" for k, v in sorted(statements.items()))
            print(f"  {sum(statements.values()) / posts:g} SQL statements a post ({per})")
            if own:
                print(f"  {round_trips(stats) / posts:g} round trips to PostgreSQL a post")
            print(
                f"  {chunks[0] * 1000:.2f} ms CPU a post, best ten; median "
                f"{chunks[len(chunks) // 2] * 1000:.2f} ms (this thread, unprofiled)"
            )
            if kind == "exercise" and batch > 1:
                print(
                    f"  per event: {calls / posts / batch:.0f} calls, "
                    f"{sum(statements.values()) / posts / batch:.2f} statements"
                )

        asyncio.run(run())


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("posts", nargs="?", type=int, default=300)
    parser.add_argument("--kind", choices=sorted(KINDS), default="exercise")
    parser.add_argument("--batch", type=int, default=1, help="exercise events a post")
    parser.add_argument("--database-url", help="a PostgreSQL server's database (else SQLite)")
    parser.add_argument("--profile", help="write the cProfile stats to this file")
    args = parser.parse_args()
    main(args.posts, args.kind, args.batch, args.database_url, args.profile)

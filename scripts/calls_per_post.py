"""Python calls per exercise post, server side: cProfile around the ASGI app, in-process.

Deterministic where wall times on a loaded machine are not: worker-thread hops run inline,
so the count is the server's whole work for a post. Usage: python scripts/calls_per_post.py [N]
"""

from __future__ import annotations

import asyncio
import cProfile
import json
import pstats
import sys
import tempfile
from datetime import UTC, datetime, timedelta
from pathlib import Path

import anyio.to_thread
from fastapi.testclient import TestClient

from app.accounts import service as accounts
from app.main import create_app
from app.migrate import upgrade
from app.settings import Settings

START = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)


async def _inline(func, *args, **kwargs):
    return func(*args)


def _set_up(client: TestClient, app) -> dict:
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
    body = {"patient_id": patient, "protocol": "tapus-exp1", "learner": "pgrl"}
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


def app_in(tmp: str):
    """A fresh app on a migrated SQLite database in ``tmp``."""
    url = f"sqlite:///{Path(tmp) / 'attune.db'}"
    upgrade(url)
    return create_app(Settings(_env_file=None, database_url=url, data_dir=tmp, cookie_secure=False))


def event_body(i: int) -> bytes:
    """The i-th post's body: one exercise, half a second after the last."""
    at = (START + timedelta(seconds=1 + i * 0.5)).isoformat()
    return json.dumps({"events": [{"id": f"e{i}", "occurred_at": at, "count": 1}]}).encode()


def threads_inline() -> None:
    """Worker-thread hops run inline, so the profile holds the server's whole work."""
    anyio.to_thread.run_sync = _inline  # type: ignore[assignment]
    asyncio.to_thread = _inline  # type: ignore[assignment]


def main(posts: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        app = app_in(tmp)
        with TestClient(app) as client:
            created = _set_up(client, app)
        path = f"/api/sessions/{created['id']}/exercise-events"
        body = event_body
        threads_inline()

        async def run() -> None:
            assert await _post(app, path, created["scale_token"], body(-1)) == 200  # warm up
            profile = cProfile.Profile()
            profile.enable()
            for i in range(posts):
                assert await _post(app, path, created["scale_token"], body(i)) == 200
            profile.disable()
            calls = pstats.Stats(profile).total_calls  # type: ignore[attr-defined]
            print(f"{posts} posts: {calls / posts:.0f} Python calls a post")

        asyncio.run(run())


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 300)

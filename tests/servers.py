"""Real servers for the tests: uvicorn in a thread or in processes, on free loopback ports."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn

from app.accounts.service import create_clinician
from app.db import make_engine, make_sessionmaker

PASSWORD = "correct-horse-battery"
HEALTH_TIMEOUT = 90.0  # a loaded shared machine takes its time to import


# --- servers -----------------------------------------------------------------------------


def wait_until_healthy(base_url: str, alive: Callable[[], bool], log: Callable[[], str]) -> None:
    """Poll the health endpoint until it answers; fail early if the server died."""
    deadline = time.monotonic() + HEALTH_TIMEOUT
    while time.monotonic() < deadline:
        if not alive():
            pytest.fail(f"the server at {base_url} stopped before it answered:\n{log()}")
        with contextlib.suppress(httpx.TransportError):
            if httpx.get(f"{base_url}/api/health", timeout=2).status_code == 200:
                return
        time.sleep(0.05)
    pytest.fail(f"the server at {base_url} did not answer within {HEALTH_TIMEOUT} s:\n{log()}")


@contextlib.contextmanager
def serve_in_thread(app) -> Iterator[str]:
    """uvicorn serving ``app`` on a free loopback port, in a background thread."""
    with socket.socket() as sock:
        # Bound here and handed to uvicorn, so no other process can take the port meanwhile.
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
        # log_config=None: uvicorn's own binds handlers to this test's captured streams, which
        # close after it; later servers' lines would hit them ("Logging error").
        config = uvicorn.Config(
            app, host="127.0.0.1", port=port, log_level="warning", log_config=None
        )
        server = uvicorn.Server(config)
        thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
        thread.start()
        try:
            base_url = f"http://127.0.0.1:{port}"
            wait_until_healthy(base_url, thread.is_alive, lambda: "(see the captured log)")
            yield base_url
        finally:
            server.should_exit = True
            thread.join(timeout=15)
            assert not thread.is_alive(), "uvicorn did not stop"


def free_ports(count: int) -> list[int]:
    """Distinct loopback ports free now (held together, so none is handed out twice)."""
    with contextlib.ExitStack() as stack:
        socks = [stack.enter_context(socket.socket()) for _ in range(count)]
        for sock in socks:
            sock.bind(("127.0.0.1", 0))
        return [sock.getsockname()[1] for sock in socks]


@contextlib.contextmanager
def serve_in_processes(
    database_url: str, tmp_path: Path, count: int, settings: dict[str, str] | None = None
) -> Iterator[list[str]]:
    """``count`` uvicorn processes serving the same database; killed whatever happens."""
    env = {
        **os.environ,
        "ATTUNE_DATABASE_URL": database_url,
        "ATTUNE_DATA_DIR": str(tmp_path),
        "ATTUNE_COOKIE_SECURE": "false",
        **(settings or {}),
    }
    processes: list[tuple[subprocess.Popen, Path]] = []
    try:
        urls = []
        for n, port in enumerate(free_ports(count)):
            log = tmp_path / f"uvicorn-{n}.log"
            with log.open("wb") as out:
                process = subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "uvicorn",
                        "app.main:app_from_environment",
                        "--factory",
                        "--host",
                        "127.0.0.1",
                        "--port",
                        str(port),
                        "--log-level",
                        "warning",
                    ],
                    env=env,
                    cwd=tmp_path,  # so that no .env of the working copy is read
                    stdout=out,
                    stderr=subprocess.STDOUT,
                )
            processes.append((process, log))
            urls.append(f"http://127.0.0.1:{port}")
        for url, (process, log) in zip(urls, processes, strict=True):
            wait_until_healthy(
                url, lambda p=process: p.poll() is None, lambda log=log: log.read_text()
            )
        yield urls
    finally:
        for process, _ in processes:
            process.terminate()
        for process, _ in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def add_clinician(database_url: str, username: str = "alice") -> None:
    engine = make_engine(database_url)
    try:
        with make_sessionmaker(engine)() as db, db.begin():
            create_clinician(db, username=username, password=PASSWORD, role="clinician")
    finally:
        engine.dispose()


def sign_in(client: httpx.Client, username: str = "alice") -> dict[str, str]:
    response = client.post("/api/auth/token", data={"username": username, "password": PASSWORD})
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


def start_session(
    client: httpx.Client, clinician: dict[str, str], *, at: str, code: str = "P-1", **body: Any
) -> tuple[int, dict[str, str]]:
    """A new patient's simulated session, started at ``at``: its id and the scale's headers."""
    patient = client.post("/api/patients", headers=clinician, json={"code": code})
    assert patient.status_code == 201, patient.text
    patient_id = patient.json()["id"]
    intake = client.post(
        f"/api/patients/{patient_id}/intake",
        headers=clinician,
        json={"instrument": "epi", "scores": {"E": 18, "N": 5, "L": 2}},
    )
    assert intake.status_code == 201, intake.text
    created = client.post(
        "/api/sessions",
        headers=clinician,
        json={"patient_id": patient_id, "protocol": "tapus-exp1", "clock": "simulated", **body},
    )
    assert created.status_code == 201, created.text
    session_id = created.json()["id"]
    started = client.post(f"/api/sessions/{session_id}/start", headers=clinician, json={"at": at})
    assert started.status_code == 200, started.text
    assert started.json()["status"] == "running"
    return session_id, {"Authorization": f"Bearer {created.json()['scale_token']}"}


def live_session(client: httpx.Client, clinician: dict, code: str) -> tuple[int, str]:
    """A started live session of a new patient: its id and its scale token."""
    patient = client.post("/api/patients", headers=clinician, json={"code": code})
    assert patient.status_code == 201, patient.text
    intake = client.post(
        f"/api/patients/{patient.json()['id']}/intake",
        headers=clinician,
        json={"instrument": "epi", "scores": {"E": 18, "N": 5, "L": 2}},
    )
    assert intake.status_code == 201, intake.text
    body = {"patient_id": patient.json()["id"], "protocol": "tapus-exp1", "clock": "live"}
    created = client.post("/api/sessions", headers=clinician, json=body)
    assert created.status_code == 201, created.text
    session_id = created.json()["id"]
    started = client.post(f"/api/sessions/{session_id}/start", headers=clinician, json={})
    assert started.status_code == 200, started.text
    return session_id, created.json()["scale_token"]

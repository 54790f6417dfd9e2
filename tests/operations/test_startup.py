"""The container's start-up without Docker: the Dockerfile's own command, then its health check."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
ATTUNE = str(Path(sys.executable).with_name("attune"))


def dockerfile(instruction: str) -> list[str]:
    """The exec-form arguments of the Dockerfile's CMD or HEALTHCHECK ... CMD."""
    text = (ROOT / "Dockerfile").read_text().replace("\\\n", " ")
    line = next(x for x in text.splitlines() if x.startswith(instruction))
    return json.loads(line[line.index("[") :])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def container_command(port: int) -> list[str]:
    """The Dockerfile's CMD, listening on loopback and a free port instead of 0.0.0.0:8000."""
    command = dockerfile("CMD")
    assert command[:2] == ["attune", "start"]
    command = [ATTUNE, *command[1:]]
    command[command.index("--host") + 1] = "127.0.0.1"
    command[command.index("--port") + 1] = str(port)
    return command


def health_command(port: int) -> list[str]:
    command = dockerfile("HEALTHCHECK")
    command = [ATTUNE, *command[1:]]
    command[command.index("--port") + 1] = str(port)
    return command


@pytest.fixture
def environment(tmp_path, database_url):
    secret = tmp_path / "admin_password"
    secret.write_text("a-long-admin-passphrase\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("ATTUNE_")}
    env.update(
        ATTUNE_DATA_DIR=str(tmp_path / "data"),
        ATTUNE_DATABASE_URL=database_url,
        ATTUNE_ADMIN_USERNAME="root",
        ATTUNE_ADMIN_PASSWORD_FILE=str(secret),
        ATTUNE_COOKIE_SECURE="false",
    )
    return env


def start(env: dict, tmp_path: Path) -> tuple[subprocess.Popen, int, Path]:
    port = free_port()
    log = tmp_path / f"server-{port}.log"
    process = subprocess.Popen(
        container_command(port),
        env=env,
        cwd=tmp_path,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
    )
    deadline = time.monotonic() + 120  # a loaded machine: a minute was seen not to do
    # Polled in-process: each run of the health command imports the whole app (seconds here).
    while not answers(port):
        assert process.poll() is None, log.read_text()
        assert time.monotonic() < deadline, log.read_text()
        time.sleep(0.1)
    # Then the container's own check says healthy (again if its 5 s ran out on a loaded machine).
    while (health := subprocess.run(health_command(port), env=env, capture_output=True)).returncode:
        assert time.monotonic() < deadline, health.stderr
    return process, port, log


def answers(port: int) -> bool:
    try:
        return httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2).status_code == 200
    except httpx.TransportError:
        return False


def stop(process: subprocess.Popen) -> None:
    process.send_signal(signal.SIGTERM)
    process.wait(timeout=30)


def test_migrate_first_admin_serve_health_and_again(environment, tmp_path, database_url):
    process, port, log = start(environment, tmp_path)
    try:
        token = httpx.post(
            f"http://127.0.0.1:{port}/api/auth/token",
            data={"username": "root", "password": "a-long-admin-passphrase"},
        )
        assert token.status_code == 200, token.text
        me = httpx.get(
            f"http://127.0.0.1:{port}/api/auth/me",
            headers={"Authorization": f"Bearer {token.json()['access_token']}"},
        )
        assert me.json()["role"] == "admin"
    finally:
        stop(process)
    said = log.read_text()
    assert re.search(r"is at migration \w+", said) and "created admin 'root'" in said
    # The same container started again: nothing to migrate, the admin left as it is.
    process, port, log = start(environment, tmp_path)
    stop(process)
    assert "admin 'root' exists; left as it is" in log.read_text()
    assert subprocess.run(health_command(port), env=environment).returncode == 1


def test_production_over_plain_http_refuses_to_start_and_says_why(environment, tmp_path):
    environment.update(ATTUNE_MODE="production", ATTUNE_COOKIE_SECURE="true")
    done = subprocess.run(
        container_command(free_port()), env=environment, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2
    assert "refuses to start" in done.stderr and "plain HTTP" in done.stderr
    assert "ATTUNE_PUBLIC_URL" in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "data" / "attune.db").exists()  # refused before touching anything


def test_an_admin_without_a_password_or_an_unreadable_secret_file_is_a_clear_error(
    environment, tmp_path
):
    environment["ATTUNE_ADMIN_PASSWORD_FILE"] = str(tmp_path / "missing")
    done = subprocess.run(
        container_command(free_port()), env=environment, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2
    assert "ATTUNE_ADMIN_PASSWORD_FILE=" in done.stderr and "No such file" in done.stderr
    del environment["ATTUNE_ADMIN_PASSWORD_FILE"]
    done = subprocess.run(
        container_command(free_port()), env=environment, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2 and "needs ATTUNE_ADMIN_PASSWORD" in done.stderr

"""Helpers for the device tests: a clock to move by hand, polling waits, a clinic server handle."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import httpx

from app.settings import Settings

HOST = "127.0.0.1"
PASSWORD = "correct-horse-battery"


class LosingAnswers(httpx.HTTPTransport):
    """The server does what each request asks, but the first answer to each of ``lose``
    (method, path ending) times out, as under load."""

    def __init__(self, *lose: tuple[str, str]) -> None:
        super().__init__()
        self.lose = set(lose)
        self.lost: list[tuple[str, str]] = []

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        response = super().handle_request(request)
        for method, end in list(self.lose):
            if request.method == method and request.url.path.endswith(end):
                response.read()
                response.close()
                self.lose.discard((method, end))
                self.lost.append((method, end))
                raise httpx.ReadTimeout("timed out (a simulated lost answer)", request=request)
        return response


def demo_settings(tmp_path: Path) -> Settings:
    """Settings for a demo run of its own in ``tmp_path``: no .env, a new SQLite database."""
    return Settings(
        _env_file=None,
        data_dir=tmp_path,
        database_url=f"sqlite:///{tmp_path / 'demo.db'}",
        cookie_secure=False,
    )


class FakeClock:
    """A monotonic clock that moves only when told; safe to read from any thread."""

    def __init__(self, start: float = 1000.0) -> None:
        self._now = start
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            return self._now

    def advance(self, seconds: float) -> None:
        with self._lock:
            self._now += seconds


def wait_for(
    predicate: Callable[[], Any], *, timeout: float = 10.0, what: str = "the condition"
) -> Any:
    """Poll until ``predicate()`` is truthy; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.005)


@dataclass
class Clinic:
    """A clinic server on a loopback port with one clinician signed in; it can be restarted."""

    settings: Any
    port: int
    url: str
    client: httpx.Client

    def _patient(self, code: str) -> int:
        """A new patient with an intake (an extrovert's EPI), ready for a session."""
        patient = self.client.post("/api/patients", json={"code": code})
        patient.raise_for_status()
        pid = patient.json()["id"]
        self.client.post(
            f"/api/patients/{pid}/intake",
            json={"instrument": "epi", "scores": {"E": 5, "N": 8, "L": 2}},
        ).raise_for_status()
        return pid

    def _create(self, body: dict[str, Any]) -> dict[str, Any]:
        created = self.client.post("/api/sessions", json=body)
        created.raise_for_status()
        return created.json()

    def new_session(self, **body: Any) -> dict[str, Any]:
        """A live session for a new patient, started; returns it with its device tokens."""
        number = len(self.client.get("/api/patients").json()) + 1
        pid = self._patient(f"P-{number:04d}")
        tapus = {"patient_id": pid, "protocol": "tapus-exp1", "learner": "pgrl", "clock": "live"}
        session = self._create(tapus | body)
        self.client.post(f"/api/sessions/{session['id']}/start").raise_for_status()
        return session

    def new_proxemics_session(self, *, clock: str, **settings: Any) -> dict[str, Any]:
        """A mitsunaga-proxemics session for a new patient, not started."""
        pid = self._patient(f"M-{uuid.uuid4().hex[:6]}")
        return self._create(
            {"patient_id": pid, "protocol": "mitsunaga-proxemics", "learner": "pgrl",
             "clock": clock, "settings": settings}
        )  # fmt: skip

    def total(self, session_id: int) -> int:
        response = self.client.get(f"/api/sessions/{session_id}")
        response.raise_for_status()
        return response.json()["exercise_total"]

    def counted(self, session_id: int) -> list[dict[str, Any]]:
        """The session's exercise_counted log entries."""
        response = self.client.get(f"/api/sessions/{session_id}/events", params={"limit": 5000})
        response.raise_for_status()
        return [e for e in response.json() if e["type"] == "exercise_counted"]


class Running:
    """A bridge's run() in a thread: ``finish()`` stops it, ``exit_code()`` waits for it."""

    started: ClassVar[
        list[Running]
    ] = []  # stopped after each test by the conftest, even if it failed

    def __init__(self, run: Callable[[threading.Event], int]) -> None:
        Running.started.append(self)
        self.stop = threading.Event()
        self.code: int | None = None
        self.thread = threading.Thread(target=self._main, args=(run,), daemon=True)
        self.thread.start()

    def _main(self, run: Callable[[threading.Event], int]) -> None:
        self.code = run(self.stop)

    def exit_code(self, timeout: float = 10.0) -> int | None:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the bridge did not stop"
        return self.code

    def finish(self, timeout: float = 10.0) -> int | None:
        self.stop.set()
        return self.exit_code(timeout)

    @property
    def alive(self) -> bool:
        return self.thread.is_alive()

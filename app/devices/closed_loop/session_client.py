"""The closed loop's calls on its session: the clinician's (the session, its start and its clock)
and the robot's (the robot command), as a clinic's devices would make them."""

from __future__ import annotations

import threading
import time
from datetime import UTC, datetime, timedelta
from typing import Any

import httpx

from app.devices.closed_loop.settings import ClosedLoopError
from app.devices.common.http import detail, device_client

# How often the watched robot says what it performs (docs/robot.md: within 15 s, or "missing").
STATUS_SECONDS = 2.0
LOST_ANSWERS = 2
"""How many timed-out answers in a row a call asks again after (the loop goes on)."""


def parse_time(text: str) -> datetime:
    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def session_origin(session: dict[str, Any]) -> datetime:
    """The clock time of session second 0: the clock time less the active seconds."""
    # A pause shifts it by the clock time that passed while paused.
    active = float(session["active_seconds"])
    return parse_time(session["clock_time"]) - timedelta(seconds=active)


def sign_in(server: str, username: str, password: str, *, timeout: float = 10.0) -> httpx.Client:
    """An httpx client on ``server`` signed in as the clinician; ClosedLoopError if not."""
    client = httpx.Client(base_url=server.rstrip("/"), timeout=timeout)
    try:
        response = client.post("/api/auth/token", data={"username": username, "password": password})
    except httpx.TransportError as exc:
        client.close()
        raise ClosedLoopError(f"cannot reach the server at {server}: {exc}") from None
    if response.status_code != 200:
        client.close()
        raise ClosedLoopError(f"cannot sign in as {username!r}: {detail(response)}")
    client.headers["Authorization"] = f"Bearer {response.json()['access_token']}"
    return client


class SessionClient:
    """One session on the server, read and moved by the patient and the bridge's threads.

    ``client`` is signed in as the session's clinician; with a ``robot_token`` the robot
    command is read as the robot reads it. Calls take turns: the patient's thread and the
    bridge's sender may both ask.
    """

    def __init__(self, client: httpx.Client, session_id: int, robot_token: str | None) -> None:
        self.client = client
        self.session_id = session_id
        self.robot_token = robot_token
        self._robot = device_client(
            str(client.base_url), robot_token, timeout=client.timeout.read or 5.0
        )
        self._lock = threading.Lock()
        self._reported: tuple[int, float] | None = None  # (version, monotonic time) last said

    @property
    def url(self) -> str:
        return f"/api/sessions/{self.session_id}"

    def _call(self, client: httpx.Client, method: str, path: str, **options: Any) -> httpx.Response:
        # Each call may be made again: reads, the clock moved to the same time, a status
        # report; a start is checked by begin(). Under load an answer can come after the
        # timeout though the server did what was asked: ask again before giving up.
        for _ in range(1 + LOST_ANSWERS):
            try:
                with self._lock:
                    return client.request(method, f"{self.url}{path}", **options)
            except httpx.TimeoutException as exc:
                lost = exc
            except httpx.TransportError as exc:
                raise ClosedLoopError(f"cannot reach the server: {exc}") from None
        raise ClosedLoopError(
            f"the server did not answer in time, {1 + LOST_ANSWERS} times: {lost}"
        )

    def session(self) -> dict[str, Any]:
        """The session as the clinician reads it."""
        return self._read("", f"session {self.session_id}")

    def timeline(self) -> dict[str, Any]:
        """The session's timeline (windows, rewards, what was learned), as the report reads it."""
        return self._read("/timeline", f"the timeline of session {self.session_id}")

    def _read(self, path: str, what: str) -> dict[str, Any]:
        response = self._call(self.client, "GET", path)
        if response.status_code != 200:
            raise ClosedLoopError(
                f"cannot read {what} (HTTP {response.status_code}): {detail(response)}"
            )
        return response.json()

    def begin(self, session: dict[str, Any], start: datetime | None) -> tuple[datetime, float]:
        """Start the session at ``start`` (or now) if not started; (origin, session seconds now)."""
        if session["status"] == "created":
            start = start or datetime.now(UTC).replace(microsecond=0)
            response = self.post("/start", {"at": start.isoformat()})
            if response.status_code == 409:  # a start asked again: the first was taken?
                read = self.session()
                if read["status"] == "running" and parse_time(read["started_at"]) == start:
                    return start, 0.0
            if response.status_code != 200:
                raise ClosedLoopError(f"cannot start the session: {detail(response)}")
            return start, 0.0
        return session_origin(session), float(session["active_seconds"])

    def status(self) -> str:
        """The session's status now (created, running, paused, finished, aborted), as cheaply
        as the server tells it: from the robot command."""
        command = self.command()
        return str(command["status"] if command is not None else self.session()["status"])

    def post(self, path: str, body: dict[str, Any]) -> httpx.Response:
        """A clinician's POST on the session (start, clock)."""
        return self._call(self.client, "POST", path, json=body)

    def command(self) -> dict[str, Any] | None:
        """The robot command, as the robot reads it; None once the session has ended."""
        client = self._robot if self.robot_token else self.client
        response = self._call(client, "GET", "/robot-command")
        # The robot token expires when the session ends.
        if response.status_code == 401 and self.robot_token and self.session()["ended"]:
            return None
        if response.status_code != 200:
            raise ClosedLoopError(
                f"cannot read the robot command (HTTP {response.status_code}): {detail(response)}"
            )
        command = response.json()
        if self.robot_token and not command["ended"]:
            self._report(command["version"])
        return command

    def _report(self, version: int) -> None:
        """The patient sees the robot do as it is told: say so, as a robot does (robot-status)."""
        now = time.monotonic()
        if self._reported is not None:
            said, at = self._reported
            if said == version and now - at < STATUS_SECONDS:
                return
        self._reported = (version, now)
        body = {"command_version": version, "healthy": True, "detail": "simulated robot"}
        self._call(self._robot, "POST", "/robot-status", json=body)  # a refusal changes nothing

    def check_tokens(self, scale_token: str) -> None:
        """Fail before anything starts when a device token is not this session's."""
        if self.robot_token:
            response = self._call(self._robot, "GET", "/robot-command")
            if response.status_code in (401, 403):
                raise ClosedLoopError(f"the robot token is refused: {detail(response)}")
        # A first health report, as the bridge sends: the one call a scale token may make
        # that counts nothing.
        probe = self._call(
            self.client,
            "POST",
            "/scale-health",
            headers={"Authorization": f"Bearer {scale_token}"},
            json={"status": "ok", "problems": [], "spool": 0},
        )
        if probe.status_code != 204:
            raise ClosedLoopError(
                f"the scale token is refused (HTTP {probe.status_code}): {detail(probe)}"
            )

    def consistent(self) -> bool | None:
        """Whether the session's log replays to its state; None if the server cannot say."""
        verdict = self._call(self.client, "GET", "/verify")
        return verdict.json()["consistent"] if verdict.status_code == 200 else None

    def close(self) -> None:
        """Close the robot's connection (the clinician's client is the caller's)."""
        self._robot.close()

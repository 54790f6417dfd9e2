"""A simulated robot: follows a session's robot command and says what it would do.

It polls ``GET /api/sessions/{id}/robot-command`` with the session's robot token every
``--poll`` seconds and acts whenever ``version`` changes: it would move to the command's
distance at its speed and say a line of the style's (or voice's) script. It holds still, keeping
the last behaviour, while the session is paused or the server cannot be reached, and stops
when the session ends (status finished or aborted, or the token has expired: 401). A clinician
may follow ``GET /api/sessions/{id}/stream`` (Server-Sent Events) instead, but the stream needs
a clinician's sign-in, which a robot does not have. docs/robot.md describes what a real robot
controller must implement.

It reports what it performs: ``POST /api/sessions/{id}/robot-status`` with ``{"command_version",
"healthy", "detail"}`` at once after acting on a new command (or when what it does changes: a
pause) and every ``status_seconds`` (2 s) otherwise, so the dashboard shows it ready, behind
or missing. A server without that endpoint (404) is told nothing more; the robot follows its
commands all the same.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import httpx

from app.devices.common.http import detail, device_client, transport_error
from app.devices.common.session_status import ENDED

log = logging.getLogger("attune.robot")

EXIT_OK = 0
EXIT_REFUSED = 3
DETAIL_CHARACTERS = 500
"""The most of its ``detail`` the server takes."""
STATUS_SECONDS = 2.0
"""How often the robot says what it performs (the server calls it missing after 15 s)."""


def describe(command: dict[str, Any], line: int = 0) -> str:
    """What the robot does for a command, e.g. "moving to 1.2 m at 0.1 m/s; saying: '...'"."""
    by_unit = {p.get("unit"): p for p in command["parameters"]}
    parts = []
    distance, speed = by_unit.get("m"), by_unit.get("m/s")
    if distance is not None:
        move = f"moving to {distance['value']:g} m"
        if speed is not None:
            move += f" at {speed['value']:g} m/s"
        parts.append(move)
    elif speed is not None:
        parts.append(f"moving at {speed['value']:g} m/s")
    for p in command["parameters"]:
        if p.get("unit") not in ("m", "m/s"):
            parts.append(f"{p['name']} {p['label']}")
    script = command.get("script") or []
    if script:
        parts.append(f"saying: {script[line % len(script)]!r}")
    return "; ".join(parts)


@dataclass(frozen=True)
class Performed:
    """A command the robot acted on."""

    version: int
    status: str
    trial: bool
    parameters: list[dict[str, Any]]
    text: str


class RobotSimulator:
    """Polls one session's robot command; ``run()`` until the session ends or is stopped."""

    def __init__(
        self,
        server: str,
        session_id: int,
        token: str,
        *,
        poll_seconds: float = 1.0,
        max_retry_seconds: float = 30.0,
        status_seconds: float = STATUS_SECONDS,
        timeout: float = 5.0,
        transport: httpx.BaseTransport | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.server = server.rstrip("/")
        self.session_id = session_id
        self.poll_seconds = poll_seconds
        self.max_retry_seconds = max(max_retry_seconds, poll_seconds)
        self.status_seconds = status_seconds
        self.client = device_client(self.server, token, timeout=timeout, transport=transport)
        self.clock = clock
        self.performed: list[Performed] = []
        self.version: int | None = None
        self.status: str | None = None
        self.ended: str | None = None
        self.reachable: bool | None = None
        self.doing: str | None = None
        """What the robot does now, in words: the ``detail`` of its status reports."""
        self.reports_taken = 0
        self._lines = 0
        self._performing: str | None = None
        self._reported_at: float | None = None
        self._status_taken = True
        self._status_problem: str | None = None

    @property
    def url(self) -> str:
        return f"/api/sessions/{self.session_id}/robot-command"

    @property
    def status_url(self) -> str:
        return f"/api/sessions/{self.session_id}/robot-status"

    @property
    def status_due(self) -> float:
        """When the next status report is due (monotonic seconds); inf: none to send."""
        if self.version is None or not self._status_taken or self.ended:
            return math.inf
        if self._reported_at is None:
            return self.clock()
        return self._reported_at + self.status_seconds

    def report(self) -> None:
        """Tell the server which command the robot performs; a failure only logs a warning."""
        if self.status_due == math.inf:
            return
        self._reported_at = self.clock()
        doing = None if self.doing is None else self.doing[:DETAIL_CHARACTERS]
        body = {"command_version": self.version, "healthy": True, "detail": doing}
        try:
            response = self.client.post(self.status_url, json=body)
        except httpx.TransportError as exc:
            self._status_failed(f"cannot send the robot's status: {transport_error(exc)}")
            return
        if response.is_success:
            self.reports_taken += 1
            if self._status_problem is not None:
                log.info("the server takes the robot's status again")
            self._status_problem = None
        elif response.status_code == 404:
            self._status_taken = False
            log.warning(
                "the server takes no robot status (HTTP 404: %s): the dashboard cannot show "
                "whether this robot is ready; following the commands all the same",
                detail(response),
            )
        elif response.status_code != 401:  # 401: the session has just ended; the read says so
            self._status_failed(
                f"the robot's status was refused (HTTP {response.status_code}: {detail(response)})"
            )

    def _status_failed(self, problem: str) -> None:
        if problem != self._status_problem:
            log.warning(problem)
        self._status_problem = problem

    def _report_if_due(self, changed: bool) -> None:
        if changed or self.clock() >= self.status_due:
            self.report()

    def step(self) -> int | None:
        """Read the command once and act on it; an exit code once the robot is to stop."""
        try:
            response = self.client.get(self.url)
        except httpx.TransportError as exc:
            return self._unreachable(transport_error(exc))
        if response.status_code >= 500 or response.status_code in (408, 429):
            return self._unreachable(f"HTTP {response.status_code}: {detail(response)}")
        if response.status_code == 401 and self.status is not None:
            # Robot tokens expire when their session ends.
            self.ended = "token expired"
            log.info("%s: the session has ended; stopping", detail(response))
            return EXIT_OK
        if response.status_code != 200:
            hint = {
                401: "the robot token is wrong or has expired",
                403: "this is not the session's robot token",
                404: "no such session on this server (or the --server URL is wrong)",
            }.get(response.status_code, "the server refuses the robot")
            log.error("HTTP %d: %s: %s", response.status_code, detail(response), hint)
            return EXIT_REFUSED
        if self.reachable is False:
            log.info("the server is reachable again")
        self.reachable = True
        known, doing = len(self.performed), self.doing
        code = self._follow(response.json())
        if code is None:
            self._report_if_due(changed=len(self.performed) > known or self.doing != doing)
        return code

    def _unreachable(self, reason: str) -> None:
        if self.reachable is not False:
            log.warning(
                "cannot reach the server (%s): holding still with the last behaviour; retrying",
                reason,
            )
        self.reachable = False
        return None

    def _follow(self, command: dict[str, Any]) -> int | None:
        status, previous = command["status"], self.status
        self.status = status
        if command["version"] != self.version:
            self.version = command["version"]
            text = describe(command, self._lines)
            self._lines += 1
            self.performed.append(
                Performed(
                    version=command["version"],
                    status=status,
                    trial=command["trial"],
                    parameters=command["parameters"],
                    text=text,
                )
            )
            if status == "running":
                trial = " (a trial)" if command["trial"] else ""
                log.info("behaviour %d%s: %s", command["version"], trial, text)
            else:
                log.info("behaviour %d, once the session runs: %s", command["version"], text)
            self._performing = text
        if status != previous:
            if status == "paused":
                log.info("the session is paused: holding still")
            elif status == "running" and previous in ("paused", "created"):
                log.info("the session is running")
            elif status == "created":
                log.info("the session has not started: waiting")
        if status in ENDED:
            self.ended = status
            log.info("the session is %s: stopping", status)
            return EXIT_OK
        self.doing = {
            "paused": "holding still: the session is paused",
            "created": "waiting: the session has not started",
        }.get(status, self._performing)
        return None

    def run(self, stop: threading.Event | None = None) -> int:
        """Poll until the session ends (0), the server refuses the robot (3) or ``stop``."""
        stop = stop or threading.Event()
        log.info(
            "simulated robot for session %d on %s, polling every %g s",
            self.session_id,
            self.server,
            self.poll_seconds,
        )
        wait, read_at = self.poll_seconds, self.clock()
        try:
            while not stop.is_set():
                if self.clock() >= read_at:
                    code = self.step()
                    if code is not None:
                        return code
                    # Back off while the server is away; poll at the usual pace otherwise.
                    if self.reachable is False:
                        wait = min(wait * 2, self.max_retry_seconds)
                    else:
                        wait = self.poll_seconds
                    read_at = self.clock() + wait
                elif self.reachable:
                    self._report_if_due(changed=False)  # between reads when --poll is long
                due = read_at if not self.reachable else min(read_at, self.status_due)
                stop.wait(max(due - self.clock(), 0.0))
            return EXIT_OK
        finally:
            self.client.close()

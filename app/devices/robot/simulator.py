"""A simulated robot: follows a session's robot command and says what it would do.

It polls ``GET /api/sessions/{id}/robot-command`` with the session's robot token every
``--poll`` seconds and acts whenever ``version`` changes: it would move to the command's
distance at its speed and say a line of the style's (or voice's) script. It holds still, keeping
the last behaviour, while the session is paused or the server cannot be reached, and stops
when the session ends (status finished or aborted, or the token has expired: 401). A clinician
may follow ``GET /api/sessions/{id}/stream`` (Server-Sent Events) instead, but the stream needs
a clinician's sign-in, which a robot does not have. docs/robot.md describes what a real robot
controller must implement.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import httpx

from app.arguments import positive_float, positive_int, server_url

log = logging.getLogger("attune.robot")

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_REFUSED = 3
ENDED = ("finished", "aborted")


def _detail(response: httpx.Response) -> str:
    try:
        body = response.json()
    except ValueError:
        return response.text.strip()[:200] or response.reason_phrase
    return str(body.get("detail", body)) if isinstance(body, dict) else str(body)[:200]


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
        timeout: float = 5.0,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        self.server = server.rstrip("/")
        self.session_id = session_id
        self.poll_seconds = poll_seconds
        self.max_retry_seconds = max(max_retry_seconds, poll_seconds)
        self.client = httpx.Client(
            base_url=self.server,
            headers={"Authorization": f"Bearer {token}"},
            timeout=httpx.Timeout(timeout, connect=min(timeout, 3.0)),
            transport=transport,
        )
        self.performed: list[Performed] = []
        self.version: int | None = None
        self.status: str | None = None
        self.ended: str | None = None
        self.reachable: bool | None = None
        self._lines = 0

    @property
    def url(self) -> str:
        return f"/api/sessions/{self.session_id}/robot-command"

    def step(self) -> int | None:
        """Read the command once and act on it; an exit code once the robot is to stop."""
        try:
            response = self.client.get(self.url)
        except httpx.TransportError as exc:
            return self._unreachable(f"{type(exc).__name__}: {exc}")
        if response.status_code >= 500 or response.status_code in (408, 429):
            return self._unreachable(f"HTTP {response.status_code}: {_detail(response)}")
        if response.status_code == 401 and self.status is not None:
            # Robot tokens expire when their session ends.
            self.ended = "token expired"
            log.info("%s: the session has ended; stopping", _detail(response))
            return EXIT_OK
        if response.status_code != 200:
            hint = {
                401: "the robot token is wrong or has expired",
                403: "this is not the session's robot token",
                404: "no such session on this server (or the --server URL is wrong)",
            }.get(response.status_code, "the server refuses the robot")
            log.error("HTTP %d: %s: %s", response.status_code, _detail(response), hint)
            return EXIT_REFUSED
        if self.reachable is False:
            log.info("the server is reachable again")
        self.reachable = True
        return self._follow(response.json())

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
        wait = self.poll_seconds
        try:
            while not stop.is_set():
                code = self.step()
                if code is not None:
                    return code
                # Back off while the server is away; poll at the usual pace otherwise.
                if self.reachable is False:
                    wait = min(wait * 2, self.max_retry_seconds)
                else:
                    wait = self.poll_seconds
                stop.wait(wait)
            return EXIT_OK
        finally:
            self.client.close()


# Command line ----------------------------------------------------------------------------


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``attune robot simulate``."""
    parser.description = parser.description or (
        "A simulated robot: polls a session's robot command and logs what it would do (move "
        "to the distance at the speed, say the style's lines) whenever the behaviour changes. "
        "Exit codes: 0 the session ended (or Ctrl-C), 2 bad arguments, 3 the server refused "
        "the token or session."
    )
    parser.add_argument("--server", required=True, type=server_url, help="clinic server URL")
    parser.add_argument("--session", required=True, type=positive_int, help="session id")
    parser.add_argument(
        "--token",
        default=os.environ.get("ATTUNE_ROBOT_TOKEN"),
        help="the session's robot token (default: $ATTUNE_ROBOT_TOKEN; one that starts with "
        "'-' is given as --token=TOKEN)",
    )
    parser.add_argument(
        "--poll", type=positive_float, default=1.0, help="seconds between reads (default 1)"
    )


def robot_main(
    args: argparse.Namespace,
    *,
    stop: threading.Event | None = None,
    configure_logging: Callable[[], None] | None = None,
) -> int:
    """Run ``attune robot simulate``; returns the exit code (0, 2 usage, 3 refused)."""
    if not args.token:
        print(
            "attune robot simulate: error: give the session's robot token with --token or "
            "$ATTUNE_ROBOT_TOKEN",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if configure_logging is not None:
        configure_logging()
    elif not logging.getLogger().handlers:
        logging.basicConfig(format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("attune.robot").setLevel(logging.INFO)
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    robot = RobotSimulator(args.server, args.session, args.token, poll_seconds=args.poll)
    try:
        return robot.run(stop)
    except KeyboardInterrupt:
        return EXIT_OK


def run_robot(argv: list[str] | None = None) -> int:
    """``attune robot simulate`` as a program of its own."""
    parser = argparse.ArgumentParser(prog="attune robot simulate")
    add_robot_arguments(parser)
    return robot_main(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(run_robot())

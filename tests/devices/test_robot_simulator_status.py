"""The simulated robot tells the server which command it performs: after each new one, every 2 s."""

from __future__ import annotations

import json
import logging
from typing import Any

import httpx
from device_helpers import FakeClock

from app.devices.robot.simulator import EXIT_OK, RobotSimulator

PARAMETERS = [
    {"name": "style", "level": 1, "label": "Supportive", "value": None, "unit": None},
    {"name": "distance", "level": 1, "label": "1.2 m", "value": 1.2, "unit": "m"},
]


class FakeServer:
    """robot-command answers what ``command`` says; robot-status posts are kept."""

    def __init__(self, status_code: int = 204) -> None:
        self.command: dict[str, Any] = {
            "status": "running",
            "version": 1,
            "parameters": PARAMETERS,
            "script": ["Well done."],
            "trial": False,
        }
        self.status_code = status_code
        self.reports: list[dict[str, Any]] = []
        self.tokens: list[str | None] = []

    def __call__(self, request: httpx.Request) -> httpx.Response:
        if request.url.path == "/api/sessions/4/robot-command":
            return httpx.Response(200, json=self.command)
        assert request.url.path == "/api/sessions/4/robot-status"
        assert request.method == "POST"
        self.tokens.append(request.headers.get("authorization"))
        self.reports.append(json.loads(request.content))
        if self.status_code == 204:
            return httpx.Response(204)
        return httpx.Response(self.status_code, json={"detail": "Not Found"})


def robot(server: FakeServer, clock: FakeClock) -> RobotSimulator:
    return RobotSimulator(
        "http://clinic", 4, "robot-token", transport=httpx.MockTransport(server), clock=clock
    )


def test_a_new_command_is_confirmed_at_once_and_then_every_2_seconds():
    server, clock = FakeServer(), FakeClock()
    simulated = robot(server, clock)
    assert simulated.step() is None
    assert server.reports == [
        {"command_version": 1, "healthy": True, "detail": simulated.performed[0].text}
    ]
    assert server.tokens == ["Bearer robot-token"]
    clock.advance(1.0)
    simulated.step()
    assert len(server.reports) == 1  # nothing new, and not 2 s yet
    clock.advance(1.0)
    simulated.step()
    assert [r["command_version"] for r in server.reports] == [1, 1]
    server.command = {**server.command, "version": 2}
    clock.advance(0.5)
    simulated.step()  # a new command: confirmed without waiting for the 2 s
    assert [r["command_version"] for r in server.reports] == [1, 1, 2]


def test_paused_and_waiting_say_so_and_an_ended_session_reports_nothing():
    server, clock = FakeServer(), FakeClock()
    server.command = {**server.command, "status": "created", "version": 0}
    simulated = robot(server, clock)
    simulated.step()
    assert server.reports[-1] == {
        "command_version": 0,
        "healthy": True,
        "detail": "waiting: the session has not started",
    }
    server.command = {**server.command, "status": "paused", "version": 3}
    simulated.step()
    assert server.reports[-1]["command_version"] == 3
    assert server.reports[-1]["detail"] == "holding still: the session is paused"
    server.command = {**server.command, "status": "running"}
    simulated.step()  # it moves again: said at once
    assert server.reports[-1]["detail"].startswith("moving to 1.2 m")
    server.command = {**server.command, "version": 4, "script": ["Lift it. " * 100]}
    simulated.step()
    assert len(server.reports[-1]["detail"]) == 500  # the most the server takes
    server.command = {**server.command, "status": "finished"}
    clock.advance(2.0)
    sent = len(server.reports)
    assert simulated.step() == EXIT_OK
    assert len(server.reports) == sent


def test_a_server_without_robot_status_is_told_once_and_the_robot_follows_on(caplog):
    caplog.set_level(logging.WARNING, logger="attune.robot")
    server, clock = FakeServer(status_code=404), FakeClock()
    simulated = robot(server, clock)
    simulated.step()
    server.command = {**server.command, "version": 2}
    clock.advance(5.0)
    simulated.step()
    assert len(server.reports) == 1
    assert [p.version for p in simulated.performed] == [1, 2]
    assert caplog.text.count("the server takes no robot status") == 1


def test_a_refused_report_is_logged_once_until_one_is_taken(caplog):
    caplog.set_level(logging.INFO, logger="attune.robot")
    server, clock = FakeServer(status_code=422), FakeClock()
    simulated = robot(server, clock)
    for _ in range(3):
        simulated.step()
        clock.advance(2.0)
    assert len(server.reports) == 3
    assert caplog.text.count("the robot's status was refused (HTTP 422") == 1
    server.status_code = 204
    simulated.step()
    assert simulated.reports_taken == 1
    assert "the server takes the robot's status again" in caplog.text

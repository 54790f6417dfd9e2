"""Helpers for the session API tests: patients with an intake, sessions and their devices."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest

# A simulated session's clock starts here; at(s) is s session seconds later.
START = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)
INTROVERT = {"E": 5, "N": 8, "L": 2}
EXTROVERT = {"E": 19, "N": 8, "L": 2}


def at(seconds: float) -> str:
    """The ISO time ``seconds`` after START, as a client sends it."""
    return (START + timedelta(seconds=seconds)).isoformat()


def event(key: str, seconds: float, count: int = 1, **fields: Any) -> dict[str, Any]:
    """An exercise event of a simulated session, ``seconds`` after START."""
    return {"id": key, "occurred_at": at(seconds), "count": count, **fields}


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


@dataclass
class Handle:
    """A created session as its users hold it: the clinician, the scale and the robot."""

    client: Any
    created: dict[str, Any]
    clinician: dict[str, str]

    # Simulated sessions' times: START + seconds, as ISO strings, and exercise events.
    at = staticmethod(at)
    event = staticmethod(event)
    start = START

    @staticmethod
    def levels(parameters: list[dict[str, Any]]) -> dict[str, int]:
        """{name: level} of a robot-command's or a session's behaviour."""
        return {p["name"]: p["level"] for p in parameters}

    @property
    def id(self) -> int:
        return self.created["id"]

    @property
    def scale(self) -> dict[str, str]:
        return bearer(self.created["scale_token"])

    @property
    def robot(self) -> dict[str, str]:
        return bearer(self.created["robot_token"])

    def url(self, suffix: str = "") -> str:
        return f"/api/sessions/{self.id}{suffix}"

    def control(self, action: str, expect: int = 200, **body: Any) -> dict[str, Any]:
        """POST a clinician's control (start, pause, ..., clock) and check its status."""
        response = self.client.post(
            self.url(f"/{action}"), headers=self.clinician, json=body or None
        )
        assert response.status_code == expect, (action, body, response.text)
        return response.json()

    def clock(self, seconds: float) -> dict[str, Any]:
        return self.control("clock", now=at(seconds))

    def exercises(self, *events: dict[str, Any], expect: int = 200) -> dict[str, Any]:
        response = self.client.post(
            self.url("/exercise-events"), headers=self.scale, json={"events": list(events)}
        )
        assert response.status_code == expect, response.text
        return response.json()

    def read(self) -> dict[str, Any]:
        response = self.client.get(self.url(), headers=self.clinician)
        assert response.status_code == 200, response.text
        return response.json()

    def command(self) -> dict[str, Any]:
        response = self.client.get(self.url("/robot-command"), headers=self.robot)
        assert response.status_code == 200, response.text
        return response.json()

    def events(self, after: int = 0) -> list[dict[str, Any]]:
        response = self.client.get(
            self.url("/events"), headers=self.clinician, params={"after": after}
        )
        assert response.status_code == 200, response.text
        return response.json()

    def timeline(self) -> dict[str, Any]:
        response = self.client.get(self.url("/timeline"), headers=self.clinician)
        assert response.status_code == 200, response.text
        return response.json()


@pytest.fixture
def record_intake(client, alice):
    """record_intake(patient_id, personality, headers=alice): an EPI intake giving it."""

    def record(patient_id: int, personality: str, headers: dict[str, str] = alice) -> None:
        scores = {"introvert": INTROVERT, "extrovert": EXTROVERT}[personality]
        response = client.post(
            f"/api/patients/{patient_id}/intake",
            headers=headers,
            json={"instrument": "epi", "scores": scores},
        )
        assert response.status_code == 201, response.text
        assert response.json()["personality"] == personality

    return record


@pytest.fixture
def make_patient(client, alice, record_intake):
    """make_patient(code, personality="introvert", headers=alice) -> id; None: no intake."""

    def make(
        code: str = "P-0001",
        personality: str | None = "introvert",
        headers: dict[str, str] = alice,
    ) -> int:
        response = client.post("/api/patients", headers=headers, json={"code": code})
        assert response.status_code == 201, response.text
        patient_id = response.json()["id"]
        if personality is not None:
            record_intake(patient_id, personality, headers)
        return patient_id

    return make


@pytest.fixture
def make_session(client, alice):
    """make_session(patient_id, headers=alice, **body) -> Handle; body as POST /api/sessions."""

    def make(patient_id: int, headers: dict[str, str] = alice, **body: Any) -> Handle:
        body = {"protocol": "tapus-exp1", **body}
        response = client.post(
            "/api/sessions", headers=headers, json={"patient_id": patient_id, **body}
        )
        assert response.status_code == 201, response.text
        return Handle(client, response.json(), headers)

    return make


@pytest.fixture
def simulated(make_patient, make_session) -> Handle:
    """An introvert's simulated-clock session (learner pgrl, seed 7), not started yet."""
    return make_session(make_patient(), learner="pgrl", clock="simulated", settings={"seed": 7})


@pytest.fixture
def running(simulated) -> Handle:
    """The simulated session, started at START."""
    simulated.control("start", at=at(0))
    return simulated

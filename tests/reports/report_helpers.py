"""Helpers for the report tests: sessions played through the API on a simulated clock."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

START = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)
INTROVERT = {"E": 5, "N": 8, "L": 6}  # L 6: the intake carries the lie-scale flag
EXTROVERT = {"E": 19, "N": 8, "L": 2}
NOTE = "Mrs Example said her shoulder hurts"  # free text that must not leave in shareable files


def at(seconds: float) -> str:
    return (START + timedelta(seconds=seconds)).isoformat()


class Played:
    """A session as its clinician holds it, with the scale's token."""

    def __init__(self, client, headers: dict[str, str], created: dict[str, Any]) -> None:
        self.client, self.headers, self.created = client, headers, created
        self.id = created["id"]
        self.keys = 0

    def url(self, suffix: str = "") -> str:
        return f"/api/sessions/{self.id}{suffix}"

    def post(self, action: str, expect: int = 200, **body: Any) -> dict[str, Any]:
        response = self.client.post(self.url(f"/{action}"), headers=self.headers, json=body or None)
        assert response.status_code == expect, (action, response.text)
        return response.json()

    def exercises(self, start: float, end: float, count: int) -> None:
        if not count:
            return
        step = (end - start) / count
        events = []
        for i in range(count):
            self.keys += 1
            events.append(
                {
                    "id": f"ev-{self.keys}",
                    "occurred_at": at(start + step * (i + 0.5)),
                    "count": 1,
                    "weight_grams": round(12.5 * self.keys, 1),
                }
            )
        scale = {"Authorization": f"Bearer {self.created['scale_token']}"}
        response = self.client.post(
            self.url("/exercise-events"), headers=scale, json={"events": events}
        )
        assert response.status_code == 200, response.text
        assert all(r["status"] == "accepted" for r in response.json()["results"])

    def window(self, start: float, end: float, count: int) -> None:
        self.exercises(start, end, count)
        self.post("clock", now=at(end))

    def read(self) -> dict[str, Any]:
        return self.client.get(self.url(), headers=self.headers).json()

    def events(self) -> list[dict[str, Any]]:
        response = self.client.get(self.url("/events"), headers=self.headers)
        assert response.status_code == 200
        return response.json()

    def report(self, format: str, expect: int = 200, headers: dict | None = None):
        response = self.client.get(
            self.url("/report"), params={"format": format}, headers=headers or self.headers
        )
        assert response.status_code == expect, (format, response.text[:500])
        return response


def add_patient(
    client,
    headers: dict[str, str],
    code: str = "P-0001",
    personality: str = "introvert",
    birth_year: int | None = 1951,
) -> int:
    """A patient with an EPI intake giving ``personality``; returns the patient's id."""
    response = client.post(
        "/api/patients", headers=headers, json={"code": code, "birth_year": birth_year}
    )
    assert response.status_code == 201, response.text
    patient_id = response.json()["id"]
    scores = INTROVERT if personality == "introvert" else EXTROVERT
    response = client.post(
        f"/api/patients/{patient_id}/intake",
        headers=headers,
        json={"instrument": "epi", "scores": scores},
    )
    assert response.status_code == 201, response.text
    return patient_id


def add_session(
    client,
    headers: dict[str, str],
    patient_id: int,
    learner: str = "thompson",
    clock: str = "simulated",
    **settings: Any,
) -> Played:
    """A five-minute session (seed 5, gate off unless told) of a simulated clock."""
    body = {
        "patient_id": patient_id,
        "protocol": "tapus-exp1",
        "learner": learner,
        "clock": clock,
        "settings": {"seed": 5, "session_minutes": 5, "gate": "off", **settings},
    }
    response = client.post("/api/sessions", headers=headers, json=body)
    assert response.status_code == 201, response.text
    return Played(client, headers, response.json())


COUNTS = [3, 5, 2, 6, 4, 7, 1, 5, 6, 4]


def play_full(s: Played) -> Played:
    """Ten 30-second windows with a pause, an override, a note, and the survey after."""
    s.post("start", at=at(0))
    s.post("notes", expect=201, text=NOTE)
    for index, count in enumerate(COUNTS[:3]):
        s.window(index * 30, index * 30 + 30, count)
    s.post("pause", at=at(95))
    s.post("resume", at=at(155))  # 60 s of pause: session time is clock time - 60 from here
    s.exercises(160, 180, COUNTS[3])
    s.post("clock", now=at(180))
    s.post("override", parameters={"style": 2})
    for index in range(4, 7):
        s.window(60 + index * 30, 90 + index * 30, COUNTS[index])
    response = s.client.delete(s.url("/override"), headers=s.headers)
    assert response.status_code == 200
    for index in range(7, 10):
        s.window(60 + index * 30, 90 + index * 30, COUNTS[index])
    assert s.read()["status"] == "finished"
    s.post(
        "survey",
        expect=201,
        preferred={"style": 2, "distance": 2, "speed": 1},
        ratings={"friendly": 6, "annoying": 2},
    )
    return s


def unzip(body: bytes) -> dict[str, str]:
    with zipfile.ZipFile(io.BytesIO(body)) as archive:
        return {name: archive.read(name).decode("utf-8") for name in archive.namelist()}


def as_json(response) -> Any:
    return json.loads(response.content)


@dataclass
class Clinic:
    """Another server, on a database of its own, with one clinician signed in."""

    app: Any
    client: Any
    headers: dict[str, str]


@contextlib.contextmanager
def clinic(template: Path, folder: Path) -> Iterator[Clinic]:
    """A clinic's server on a fresh SQLite database in ``folder``, with clinician carol."""
    from fastapi.testclient import TestClient

    from app.accounts import service
    from app.main import create_app
    from app.settings import Settings

    path = folder / "other-clinic.db"
    shutil.copy(template, path)
    settings = Settings(
        _env_file=None,
        database_url=f"sqlite:///{path}",
        data_dir=folder / "other",
        cookie_secure=False,
    )
    app = create_app(settings)
    with TestClient(app) as client:
        with app.state.sessionmaker() as db, db.begin():
            service.create_clinician(
                db, username="carol", password="carol-password-1", role="clinician"
            )
        response = client.post(
            "/api/auth/token", data={"username": "carol", "password": "carol-password-1"}
        )
        assert response.status_code == 200, response.text
        yield Clinic(app, client, {"Authorization": f"Bearer {response.json()['access_token']}"})

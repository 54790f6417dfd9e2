"""Bad input is the client's error (4xx with a message), never the server's (500)."""

from __future__ import annotations

import json

import pytest

HUGE = "99999999999999999999"
PAST_INT = str(2**31)


@pytest.mark.parametrize("session_id", [HUGE, PAST_INT, "0", "-1"])
@pytest.mark.parametrize(
    ("method", "suffix", "device"),
    [
        ("GET", "", False),
        ("GET", "/events", False),
        ("GET", "/report?format=json", False),
        ("POST", "/notes", False),
        ("POST", "/exercise-events", True),
        ("POST", "/scale-health", True),
        ("GET", "/robot-command", True),
    ],
)
def test_ids_past_the_integer_range_are_a_422(client, alice, session_id, method, suffix, device):
    client.cookies.clear()
    headers = {"Authorization": "Bearer not-a-device-token"} if device else alice
    body = {"events": []} if suffix == "/exercise-events" else {"text": "x"}
    response = client.request(
        method,
        f"/api/sessions/{session_id}{suffix}",
        headers=headers,
        json=body if method == "POST" else None,
    )
    assert response.status_code == 422, response.text
    assert "session_id" in response.json()["detail"]


def test_patient_ids_past_the_range_are_a_422(client, alice):
    for path in (f"/api/patients/{HUGE}", f"/api/patients/{HUGE}/intakes"):
        assert client.get(path, headers=alice).status_code == 422
    response = client.get("/api/sessions", headers=alice, params={"patient_id": HUGE})
    assert response.status_code == 422
    response = client.get("/api/studies/export", headers=alice, params={"patient_ids": HUGE})
    assert response.status_code == 422
    response = client.post("/api/sessions", headers=alice, json={"patient_id": int(HUGE)})
    assert response.status_code == 422


def post_raw(client, url: str, headers: dict[str, str], text: str):
    """POST ``text`` as JSON exactly as written (json= would refuse NaN itself)."""
    headers = {**headers, "Content-Type": "application/json"}
    return client.post(url, headers=headers, content=text.encode())


@pytest.mark.parametrize("number", ["NaN", "Infinity", "-Infinity"])
def test_nan_and_infinity_are_refused_in_overrides_and_scale_health(running, number):
    s = running
    override = f'{{"parameters": {{"style": {number}}}}}'
    response = post_raw(s.client, s.url("/override"), s.clinician, override)
    assert response.status_code == 422, response.text
    health = f'{{"status": "ok", "last_reading_grams": {number}, "seconds_since_reading": 1}}'
    response = post_raw(s.client, s.url("/scale-health"), s.scale, health)
    assert response.status_code == 422, response.text
    assert s.read()["scale_health"] is None
    assert all(number not in json.dumps(e) for e in s.events())


def test_nul_bytes_are_a_4xx_where_they_cannot_be_kept_and_a_note_keeps_one(client, alice, running):
    response = client.get("/api/patients", headers=alice, params={"search": "P\x00"})
    assert response.status_code == 422
    # A note is kept as written, on both databases (PostgreSQL's json column holds a \u0000).
    response = client.post(running.url("/notes"), headers=alice, json={"text": "a\x00b"})
    assert response.status_code == 201, response.text
    assert any(e["data"].get("text") == "a\x00b" for e in running.events())
    signed_in = client.post("/api/auth/token", data={"username": "al\x00ice", "password": "x" * 8})
    assert signed_in.status_code == 401

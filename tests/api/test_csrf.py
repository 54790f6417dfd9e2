"""Cross-site request forgery: a cookie alone never changes anything; bearer clients unaffected."""

from __future__ import annotations

import pytest

from app.api.deps import TOKEN_COOKIE

CSRF = {"X-Attune-CSRF": "1"}


@pytest.fixture
def cookie_session(client, make_user, running):
    """A running session, the client holding alice's sign-in cookie only (no bearer header)."""
    client.cookies.clear()
    response = client.post(
        "/api/auth/token", data={"username": "alice", "password": "correct-horse-battery"}
    )
    assert response.status_code == 200
    assert TOKEN_COOKIE in client.cookies
    return running


def status(client, handle) -> str:
    return client.get(handle.url(), headers=handle.clinician).json()["status"]


@pytest.mark.parametrize(
    "headers",
    [
        # A plain form-like body from a page on another origin (what a hostile page can send).
        {"Origin": "http://evil.example", "Content-Type": "text/plain"},
        {"Sec-Fetch-Site": "same-site", "Content-Type": "text/plain"},
        {"Sec-Fetch-Site": "cross-site"},
        {"Origin": "null"},
        # Same origin but without the header a foreign page cannot send.
        {"Content-Type": "text/plain"},
        {},
    ],
)
def test_a_cookie_signed_abort_without_proof_is_refused(client, cookie_session, headers):
    response = client.post(cookie_session.url("/abort"), headers=headers, content=b"")
    assert response.status_code == 403, response.text
    detail = response.json()["detail"]
    assert "cross-origin" in detail or "X-Attune-CSRF" in detail
    assert status(client, cookie_session) == "running"


def test_the_dashboards_own_request_passes(client, cookie_session):
    headers = {**CSRF, "Origin": "http://testserver", "Sec-Fetch-Site": "same-origin"}
    response = client.post(cookie_session.url("/pause"), headers=headers, json={})
    assert response.status_code == 200, response.text
    assert response.json()["status"] == "paused"


def test_the_header_does_not_excuse_another_origin(client, cookie_session):
    headers = {**CSRF, "Origin": "http://127.0.0.1:9999"}
    response = client.post(cookie_session.url("/abort"), headers=headers, json={})
    assert response.status_code == 403
    assert status(client, cookie_session) == "running"


@pytest.mark.parametrize("content_type", ["text/plain", "application/x-www-form-urlencoded"])
def test_state_changing_bodies_must_be_json(client, running, content_type):
    client.cookies.clear()
    response = client.post(
        running.url("/notes"),
        headers={**running.clinician, "Content-Type": content_type},
        content=b'{"text": "hello"}',
    )
    assert response.status_code == 415
    assert "JSON" in response.json()["detail"]


def test_bearer_and_device_clients_need_no_header(client, running):
    client.cookies.clear()
    assert client.post(running.url("/pause"), headers=running.clinician).status_code == 200
    batch = {"events": [running.event("e1", 1)]}
    response = client.post(running.url("/exercise-events"), headers=running.scale, json=batch)
    assert response.status_code == 200


def test_sign_in_from_another_origin_is_refused(client, make_user):
    make_user("alice")
    response = client.post(
        "/api/auth/token",
        data={"username": "alice", "password": "correct-horse-battery"},
        headers={"Origin": "http://evil.example"},
    )
    assert response.status_code == 403

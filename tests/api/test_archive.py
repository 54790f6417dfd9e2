"""Archiving: the clinic files away sessions it is done with; nothing in them changes."""

from __future__ import annotations

from datetime import datetime

import pytest

from app.api.deps import TOKEN_COOKIE
from app.db import utcnow


def listed(client, headers, **params) -> list[int]:
    response = client.get("/api/sessions", headers=headers, params=params)
    assert response.status_code == 200, response.text
    return [item["id"] for item in response.json()["items"]]


def post(session, action: str, expect: int = 200, headers=None):
    response = session.client.post(
        session.url(f"/{action}"), headers=session.clinician if headers is None else headers
    )
    assert response.status_code == expect, response.text
    return response.json()


@pytest.fixture
def clinic(make_patient, make_session):
    """Four sessions of alice's: not started, running, finished and aborted."""
    sessions = {}
    for n, state in enumerate(("created", "running", "finished", "aborted")):
        s = make_session(make_patient(f"P-{n}"), clock="simulated", settings={"seed": 3})
        if state != "created":
            s.control("start", at=s.at(0))
        if state == "finished":
            s.control("stop", at=s.at(40))
        if state == "aborted":
            s.control("abort", at=s.at(5))
        sessions[state] = s
    return sessions


def test_archived_sessions_leave_the_list_until_asked_for(client, alice, clinic):
    ids = {state: s.id for state, s in clinic.items()}
    before = utcnow()
    for state in ("created", "finished", "aborted"):
        read = post(clinic[state], "archive")
        assert read["archived"] is True and read["status"] == state
        assert before <= datetime.fromisoformat(read["archived_at"]) <= utcnow()
    assert listed(client, alice) == [ids["running"]]
    assert listed(client, alice, archived="false") == [ids["running"]]
    assert listed(client, alice, archived="true") == [
        ids["aborted"],
        ids["finished"],
        ids["created"],
    ]
    assert len(listed(client, alice, archived="all")) == 4
    page = client.get("/api/sessions", headers=alice, params={"archived": "all"}).json()
    assert page["total"] == 4
    assert {i["id"]: i["archived"] for i in page["items"]} == {
        ids["created"]: True,
        ids["running"]: False,
        ids["finished"]: True,
        ids["aborted"]: True,
    }
    # The other filters still apply within the archive.
    assert listed(client, alice, archived="true", status="finished") == [ids["finished"]]
    assert (
        client.get("/api/sessions", headers=alice, params={"archived": "true"}).json()["total"] == 3
    )


def test_unarchiving_brings_a_session_back_and_archiving_twice_keeps_the_first_time(
    client, alice, clinic
):
    finished = clinic["finished"]
    first = post(finished, "archive")["archived_at"]
    assert post(finished, "archive")["archived_at"] == first
    read = post(finished, "unarchive")
    assert (read["archived"], read["archived_at"]) == (False, None)
    assert finished.id in listed(client, alice)
    assert post(finished, "unarchive")["archived"] is False


@pytest.mark.parametrize("state", ["running", "paused"])
def test_a_session_in_progress_cannot_be_archived(client, alice, clinic, state):
    s = clinic["running"]
    if state == "paused":
        s.control("pause", at=s.at(10))
    response = s.client.post(s.url("/archive"), headers=s.clinician)
    assert response.status_code == 409
    assert f"is {state}" in response.json()["detail"]
    assert s.read()["archived"] is False and s.id in listed(client, alice)


def test_archiving_changes_nothing_in_the_session(clinic):
    s = clinic["finished"]
    before = s.read()
    log = s.events()
    post(s, "archive")
    post(s, "unarchive")
    assert s.events() == log
    after = s.read()
    assert {k: v for k, v in after.items() if k != "devices"} == {
        k: v for k, v in before.items() if k != "devices"
    }
    assert s.client.get(s.url("/verify"), headers=s.clinician).json()["consistent"]


def test_a_session_started_after_it_was_archived_shows_in_the_list(client, alice, clinic):
    s = clinic["created"]
    post(s, "archive")
    s.control("start", at=s.at(0))
    assert s.id in listed(client, alice)
    assert s.read()["archived"] is True  # still filed: once over, it leaves the list again


def test_only_the_sessions_clinician_or_an_admin_archives_it(clinic, bob, admin):
    s = clinic["finished"]
    assert "not found" in post(s, "archive", expect=404, headers=bob)["detail"]
    assert post(s, "archive", headers=admin)["archived"] is True
    missing = s.client.post("/api/sessions/999999/archive", headers=s.clinician)
    assert missing.status_code == 404


def test_a_cookie_signed_archive_needs_the_csrf_header(client, alice, clinic):
    s = clinic["finished"]
    client.cookies.clear()
    signed = client.post(
        "/api/auth/token", data={"username": "alice", "password": "correct-horse-battery"}
    )
    assert signed.status_code == 200 and TOKEN_COOKIE in client.cookies
    refused = client.post(s.url("/archive"))
    assert refused.status_code == 403 and "X-Attune-CSRF" in refused.json()["detail"]
    allowed = client.post(s.url("/archive"), headers={"X-Attune-CSRF": "1"})
    assert allowed.status_code == 200 and allowed.json()["archived"] is True


def test_an_unknown_archived_filter_is_422(client, alice):
    response = client.get("/api/sessions", headers=alice, params={"archived": "maybe"})
    assert response.status_code == 422
    assert "archived must be one of false, true, all" in response.json()["detail"]

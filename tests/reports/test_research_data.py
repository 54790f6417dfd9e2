"""A researcher's study data: pseudonyms for codes, sessions that are over, no free text."""

from __future__ import annotations

import csv
import io
import re

import pytest
from fastapi.testclient import TestClient
from report_helpers import NOTE, at, play_full, unzip

from app.cli import main
from app.main import create_app
from app.reports.pseudonyms import KEY_FILE

PSEUDONYM = re.compile(r"^R-[A-Z2-7]{10}$")


def rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


@pytest.fixture
def researcher(make_user) -> dict[str, str]:
    return make_user("rita", role="researcher")


@pytest.fixture
def study(client, alice, bob, make_patient, new_session):
    """Alice's A (a full session with a note, one running), Bob's C (a stopped session)."""
    a = make_patient("A-1")
    c = make_patient("C-3", headers=bob)
    full = play_full(new_session(a))
    running = new_session(a, learner="pgrl")
    running.post("start", at=at(0))
    stopped = new_session(c, headers=bob)
    stopped.post("start", at=at(0))
    stopped.window(0, 30, 2)
    scale = {"Authorization": f"Bearer {stopped.created['scale_token']}"}
    held = {"id": "h1", "occurred_at": at(31), "count": 1, "reason": "late"}
    reported = client.post(stopped.url("/held-events"), headers=scale, json={"events": [held]})
    assert reported.status_code == 200, reported.text
    stopped.post("held-events/h1/accept")  # by bob: his username is in the log
    stopped.post("stop", at=at(40), reason="Mrs Example felt dizzy")
    return {"patients": (a, c), "sessions": (full, running, stopped)}


def participants(client, headers) -> list[dict]:
    response = client.get("/api/studies/participants", headers=headers)
    assert response.status_code == 200, response.text
    return response.json()


def test_a_researcher_sees_every_participant_under_a_pseudonym_only(
    client, study, researcher, alice
):
    seen = participants(client, researcher)
    full, _running, stopped = study["sessions"]
    assert len(seen) == 2
    for participant in seen:
        assert PSEUDONYM.match(participant["pseudonym"])
        assert participant["code"] is None and participant["patient_id"] is None
    assert sorted(s["id"] for p in seen for s in p["sessions"]) == sorted([full.id, stopped.id])
    # The same pseudonym every time, and the clinician's view of their patient shows it too.
    assert participants(client, researcher) == seen
    [own] = participants(client, alice)
    assert own["code"] == "A-1" and own["pseudonym"] in {p["pseudonym"] for p in seen}
    assert "A-1" not in str(seen) and "C-3" not in str(seen)


def test_a_researchers_export_holds_pseudonyms_and_sessions_that_are_over(
    client, study, researcher, alice
):
    response = client.get("/api/studies/export", headers=researcher)
    assert response.status_code == 200, response.text
    files = unzip(response.content)
    text = "".join(files.values())
    assert "A-1" not in text and "C-3" not in text
    assert NOTE not in text and "dizzy" not in text and "bob" not in text
    assert "held_resolved" in text  # the decision is there, not who made it
    full, _running, stopped = study["sessions"]
    listed = rows(files["sessions.csv"])
    assert sorted(int(r["session_id"]) for r in listed) == sorted([full.id, stopped.id])
    names = {p["pseudonym"] for p in participants(client, researcher)}
    for table in ("sessions.csv", "windows.csv", "events.csv"):
        assert {r["patient_code"] for r in rows(files[table])} <= names
    # The birth year is no finer than a clinician's export gives (the year).
    assert {r["birth_year"] for r in listed} <= {"1951"}


def test_a_researcher_chooses_participants_by_pseudonym_never_by_patient_id(
    client, study, researcher, alice
):
    a, _c = study["patients"]
    refused = client.get("/api/studies/export", headers=researcher, params={"patient_ids": a})
    assert refused.status_code == 403 and "pseudonym" in refused.json()["detail"]
    [own] = participants(client, alice)
    chosen = client.get(
        "/api/studies/export", headers=researcher, params={"participants": own["pseudonym"]}
    )
    assert chosen.status_code == 200, chosen.text
    listed = rows(unzip(chosen.content)["sessions.csv"])
    assert {r["patient_code"] for r in listed} == {own["pseudonym"]}
    unknown = client.get(
        "/api/studies/export", headers=researcher, params={"participants": "R-AAAAAAAAAA"}
    )
    assert unknown.status_code == 404


def test_a_studied_timeline_withholds_free_text(client, study, researcher, alice):
    full, running, _stopped = study["sessions"]
    timeline = client.get(f"/api/studies/sessions/{full.id}", headers=researcher)
    assert timeline.status_code == 200, timeline.text
    assert NOTE not in timeline.text
    assert any(m["type"] == "note" for m in timeline.json()["marks"])
    assert timeline.json()["seconds_at_level"]
    # Only finished sessions are study data: a running one answers as a missing one.
    assert client.get(f"/api/studies/sessions/{running.id}", headers=researcher).status_code == 404
    missing = client.get(f"/api/studies/sessions/{running.id + 100}", headers=researcher)
    assert missing.status_code == 404


def test_a_researcher_opens_no_patient_or_session(client, study, researcher):
    full, _running, _stopped = study["sessions"]
    a, _c = study["patients"]
    for path in (f"/api/patients/{a}", f"/api/sessions/{full.id}", "/api/sessions"):
        response = client.get(path, headers=researcher)
        assert response.status_code == 403 and "researcher" in response.json()["detail"]


def test_pseudonyms_are_stable_under_one_key_and_change_with_another(
    client, settings, study, researcher, make_user
):
    before = {p["pseudonym"] for p in participants(client, researcher)}
    assert (settings.data_dir / KEY_FILE).stat().st_mode & 0o077 == 0  # the owner's only
    again = create_app(settings)  # a restart, or another worker: the key file is the same
    with TestClient(again) as other:
        assert {p["pseudonym"] for p in participants(other, researcher)} == before
    keyed = create_app(settings.model_copy(update={"pseudonym_key": "k" * 32}))
    with TestClient(keyed) as other:
        after = {p["pseudonym"] for p in participants(other, researcher)}
    assert len(after) == 2 and after.isdisjoint(before)


def test_the_admin_api_creates_a_researcher_and_refuses_an_unknown_role(client, admin):
    made = client.post(
        "/api/clinicians",
        headers=admin,
        json={"username": "rhea", "password": "long-enough-1", "role": "researcher"},
    )
    assert made.status_code == 201 and made.json()["role"] == "researcher"
    bad = client.post(
        "/api/clinicians",
        headers=admin,
        json={"username": "rex", "password": "long-enough-1", "role": "auditor"},
    )
    assert bad.status_code == 422
    assert all(role in bad.text for role in ("admin", "clinician", "researcher"))


def test_attune_user_create_takes_a_role(settings, monkeypatch, capsys, client):
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.database_url)
    monkeypatch.setenv("ATTUNE_PASSWORD", "long-enough-1")
    assert main(["user", "create", "rhea", "--role", "researcher"]) == 0
    assert main(["user", "create", "root2", "--admin"]) == 0
    assert main(["user", "create", "nina"]) == 0
    out = capsys.readouterr().out
    assert "created researcher 'rhea'" in out
    assert "created admin 'root2'" in out and "created clinician 'nina'" in out
    for wrong in (["--role", "auditor"], ["--admin", "--role", "clinician"]):
        with pytest.raises(SystemExit) as caught:
            main(["user", "create", "rex", *wrong])
        assert caught.value.code == 2
    err = capsys.readouterr().err
    assert "'admin', 'clinician', 'researcher'" in err
    signed = client.post("/api/auth/token", data={"username": "rhea", "password": "long-enough-1"})
    token = signed.json()["access_token"]
    me = client.get("/api/auth/me", headers={"Authorization": f"Bearer {token}"})
    assert me.json()["role"] == "researcher"

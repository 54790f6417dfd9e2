"""Held events: what the server would not count waits for a clinician, and is never lost."""

from __future__ import annotations

import csv
import io
import zipfile
from datetime import UTC, datetime, timedelta

from app.db import utcnow


def live(make_patient, make_session):
    session = make_session(make_patient(), learner="pgrl", clock="live", settings={"seed": 2})
    session.control("start")
    return session


def held_event(key: str, occurred: datetime, reason: str, **fields) -> dict:
    return {
        "id": key,
        "occurred_at": occurred.isoformat(),
        "count": 1,
        "weight_grams": 6.2,
        "reason": reason,
        **fields,
    }


def report(session, *events, headers=None):
    response = session.client.post(
        session.url("/held-events"),
        headers=headers or session.scale,
        json={"events": list(events)},
    )
    assert response.status_code == 200, response.text
    return {r["id"]: r["status"] for r in response.json()["results"]}


def held(session, headers=None):
    response = session.client.get(session.url("/held-events"), headers=headers or session.clinician)
    assert response.status_code == 200, response.text
    return {e["id"]: e for e in response.json()}


def decide(session, key, resolution, expect=200, headers=None):
    response = session.client.post(
        session.url(f"/held-events/{key}/{resolution}"), headers=headers or session.clinician
    )
    assert response.status_code == expect, response.text
    return response.json()


def test_a_clinician_accepts_a_held_event_at_its_corrected_time(make_patient, make_session):
    session = live(make_patient, make_session)
    now = utcnow()
    wrong = now + timedelta(minutes=10)  # the bridge's clock was 10 minutes ahead
    estimate = now - timedelta(seconds=3)
    event = held_event("b-1", wrong, "HTTP 422: ahead", estimated_at=estimate.isoformat())
    assert report(session, event) == {"b-1": "held"}
    assert report(session, event) == {"b-1": "held"}  # reported again: logged once
    assert [e["type"] for e in session.events()].count("exercise_held") == 1
    listed = held(session)["b-1"]
    assert listed["status"] == "held" and listed["reason"] == "HTTP 422: ahead"
    assert session.read()["exercise_total"] == 0

    accepted = decide(session, "b-1", "accept")
    assert accepted["status"] == "accepted" and accepted["resolved_by"] == "alice"
    assert session.read()["exercise_total"] == 1
    counted = [e for e in session.events() if e["type"] == "exercise_counted"]
    assert datetime.fromisoformat(counted[0]["data"]["occurred_at"]) == estimate
    # The bridge learns it and lets go; its own resend of the event is a duplicate.
    assert report(session, event) == {"b-1": "accepted"}
    body = {k: event[k] for k in ("id", "occurred_at", "count", "weight_grams")}
    again = session.client.post(
        session.url("/exercise-events"), headers=session.scale, json={"events": [body]}
    )
    assert again.json()["results"][0]["status"] == "duplicate"
    assert session.read()["exercise_total"] == 1
    verified = session.client.get(session.url("/verify"), headers=session.clinician).json()
    assert verified["consistent"], verified


def test_discarded_events_are_never_counted_and_each_is_decided_once(make_patient, make_session):
    session = live(make_patient, make_session)
    early = utcnow() - timedelta(hours=1)
    report(session, held_event("b-1", early, "it happened before the session started"))
    assert decide(session, "b-1", "discard")["status"] == "discarded"
    assert report(session, held_event("b-1", early, "x")) == {"b-1": "discarded"}
    conflict = decide(session, "b-1", "accept", expect=409)
    assert "already discarded" in conflict["detail"]
    assert decide(session, "b-9", "accept", expect=404)["detail"].endswith("no event 'b-9'")
    assert session.read()["exercise_total"] == 0


def test_a_paused_session_takes_a_held_event_once_resumed(make_patient, make_session):
    session = live(make_patient, make_session)
    report(session, held_event("b-1", utcnow(), "not counted: the session is paused"))
    session.control("pause")
    assert "resume" in decide(session, "b-1", "accept", expect=409)["detail"]
    session.control("resume")
    decide(session, "b-1", "accept")
    assert session.read()["exercise_total"] == 1


def test_held_events_before_the_start_can_be_reported_and_discarded(make_patient, make_session):
    session = make_session(make_patient(), learner="pgrl", clock="live")
    report(session, held_event("b-1", datetime(2025, 1, 1, tzinfo=UTC), "not started"))
    assert "created" in decide(session, "b-1", "accept", expect=409)["detail"]
    decide(session, "b-1", "discard")


def test_only_the_sessions_scale_and_clinician_see_its_held_events(
    make_patient, make_session, bob, client
):
    session = live(make_patient, make_session)
    event = held_event("b-1", utcnow(), "why")
    wrong = client.post(
        session.url("/held-events"),
        headers={"Authorization": "Bearer not-a-token"},
        json={"events": [event]},
    )
    assert wrong.status_code == 403
    assert client.get(session.url("/held-events"), headers=bob).status_code == 404
    report(session, event)
    assert decide(session, "b-1", "accept", expect=404, headers=bob)
    bad = client.post(
        session.url("/held-events"), headers=session.scale, json={"events": [{"id": "b-2"}]}
    )
    assert bad.status_code == 422 and "occurred_at" in bad.json()["detail"]


def test_the_server_time_endpoint_gives_microseconds_without_sign_in(client):
    before = utcnow()
    answer = client.get("/api/time")
    assert answer.status_code == 200
    now = datetime.fromisoformat(answer.json()["now"])
    assert before <= now <= utcnow()


def test_an_event_counted_meanwhile_is_accepted_without_counting_it_twice(
    make_patient, make_session
):
    session = live(make_patient, make_session)
    event = held_event("b-1", utcnow(), "HTTP 503 once")
    report(session, event)
    body = {k: event[k] for k in ("id", "occurred_at", "count", "weight_grams")}
    session.exercises(body)  # a resend got through before the clinician looked
    assert decide(session, "b-1", "accept")["status"] == "accepted"
    assert session.read()["exercise_total"] == 1


def exported(session, export_format: str):
    """The session's report in a format: CSV as {file: rows}, HTML as text, FHIR as JSON."""
    response = session.client.get(
        session.url("/report"), headers=session.clinician, params={"format": export_format}
    )
    assert response.status_code == 200, response.text
    if export_format == "csv":
        with zipfile.ZipFile(io.BytesIO(response.content)) as archive:
            return {
                name: list(csv.DictReader(io.TextIOWrapper(archive.open(name), "utf-8")))
                for name in archive.namelist()
            }
    return response.text if export_format == "html" else response.json()


def test_a_held_event_counted_after_the_end_corrects_the_total_not_the_learning(
    make_patient, make_session
):
    session = live(make_patient, make_session)
    session.exercises({"id": "s-1", "occurred_at": utcnow().isoformat(), "count": 2})
    report(session, held_event("b-1", utcnow() + timedelta(minutes=10), "HTTP 422: ahead"))
    report(session, held_event("b-2", utcnow() - timedelta(hours=1), "before the start"))
    session.control("stop")
    before = session.read()
    windows = session.client.get(session.url("/timeline"), headers=session.clinician).json()
    assert before["status"] == "finished" and before["exercise_total"] == 2

    accepted = decide(session, "b-1", "accept")
    assert accepted["status"] == "accepted" and accepted["counted_after_end"] is True
    assert decide(session, "b-2", "discard")["status"] == "discarded"

    after = session.read()
    assert after["exercise_total"] == 3 and after["status"] == "finished"
    # The learner and the windows never see it: the robot's behaviour and the windows stand.
    assert after["behaviour_version"] == before["behaviour_version"]
    timeline = session.client.get(session.url("/timeline"), headers=session.clinician).json()
    assert timeline["windows"] == windows["windows"]
    log = session.events()
    late = [e for e in log if e["type"] == "exercise_counted_late"]
    assert len(late) == 1 and late[0]["data"]["by"] == "alice" and late[0]["data"]["count"] == 1
    assert log[-1]["type"] == "held_resolved"
    assert not {"window_closed", "learner_iteration"} & {
        e["type"] for e in log[log.index(late[0]) :]
    }
    assert (
        held(session)["b-1"]["counted_after_end"] and not held(session)["b-2"]["counted_after_end"]
    )
    verified = session.client.get(session.url("/verify"), headers=session.clinician).json()
    assert verified["consistent"], verified
    summary = session.client.get(
        session.url("/report"), headers=session.clinician, params={"format": "json"}
    ).json()["summary"]
    assert summary["exercise_total"] == 3 and summary["exercises_counted_late"] == 1
    assert summary["exercises_in_open_window"] == 0
    # Every export says how many were counted after the end, and its sums still add up.
    assert exported(session, "csv")["sessions.csv"][0]["exercises_counted_late"] == "1"
    assert "Counted after the end" in exported(session, "html")
    bundle = exported(session, "fhir")
    [total] = [
        r["resource"]
        for r in bundle["entry"]
        if r["resource"].get("code", {}).get("coding", [{}])[0].get("code")
        == "exercises-in-session"
    ]
    [late] = total["component"]
    assert late["code"]["coding"][0]["code"] == "exercises-counted-late"
    assert total["valueQuantity"]["value"] == 3 and late["valueQuantity"]["value"] == 1


def test_an_aborted_sessions_held_events_can_still_be_discarded_or_counted(
    make_patient, make_session
):
    session = live(make_patient, make_session)
    report(session, held_event("b-1", utcnow(), "x"), held_event("b-2", utcnow(), "y"))
    session.control("abort")
    assert decide(session, "b-1", "discard")["status"] == "discarded"
    assert decide(session, "b-2", "accept")["counted_after_end"] is True
    assert session.read()["exercise_total"] == 1
    assert decide(session, "b-2", "discard", expect=409)["detail"].endswith("already accepted")


def test_held_frames_are_listed_with_the_pencils_and_can_only_be_discarded(
    make_patient, make_session
):
    s = make_session(
        make_patient(), protocol="mitsunaga-proxemics", learner="pgrl", clock="live",
        settings={"seed": 3},
    )  # fmt: skip
    s.control("start")
    mocap = {"Authorization": f"Bearer {s.created['mocap_token']}"}
    now = utcnow()
    late = "30 frame(s) of batch mocap-1f-6: late: its behaviour closed"
    batch = {
        "id": "mocap-1f-7",
        "occurred_at": now.isoformat(),
        "last_at": (now + timedelta(seconds=0.5)).isoformat(),
        "frames": 30,
        "reason": late,
    }

    def report_frames(headers=mocap, expect=200):
        response = s.client.post(s.url("/held-frames"), headers=headers, json={"batches": [batch]})
        assert response.status_code == expect, response.text
        return response.json()["results"] if expect == 200 else response.json()

    assert report_frames() == [{"id": "mocap-1f-7", "status": "held"}]
    assert report_frames() == [{"id": "mocap-1f-7", "status": "held"}]  # logged once
    assert [e["type"] for e in s.events()].count("pose_held") == 1
    assert report(s, held_event("b-1", now, "HTTP 422: ahead")) == {"b-1": "held"}
    listed = held(s)
    kinds = {key: e["kind"] for key, e in listed.items()}
    assert kinds == {"b-1": "exercise", "mocap-1f-7": "pose"}
    assert listed["mocap-1f-7"]["frames"] == 30 and listed["mocap-1f-7"]["reason"] == late
    refused = decide(s, "mocap-1f-7", "accept", expect=409)
    assert "discard them" in refused["detail"]
    assert decide(s, "mocap-1f-7", "discard")["resolved_by"] == "alice"
    assert report_frames() == [{"id": "mocap-1f-7", "status": "discarded"}]  # the bridge lets go
    assert held(s)["b-1"]["status"] == "held"  # the pencils wait for their own decision
    assert "mocap token" in report_frames(headers=s.scale, expect=403)["detail"]


def test_the_motion_capture_bridges_health_reaches_the_session(make_patient, make_session):
    s = make_session(
        make_patient(), protocol="mitsunaga-proxemics", learner="pgrl", clock="live",
        settings={"seed": 3},
    )  # fmt: skip
    s.control("start")
    read = s.client.get(s.url(""), headers=s.clinician).json()
    assert read["mocap_health"] is None and read["devices"]["mocap"]["state"] == "missing"
    health = {"status": "warning", "problems": ["server unreachable for 12 s"], "spool": 24}
    response = s.client.post(
        s.url("/mocap-health"),
        headers={"Authorization": f"Bearer {s.created['mocap_token']}"},
        json={**health, "held": 1, "frames_read": 900, "seconds_since_frame": 0.1},
    )
    assert response.status_code == 204, response.text
    read = s.client.get(s.url(""), headers=s.clinician).json()
    assert read["mocap_health"]["spool"] == 24 and read["mocap_health"]["held"] == 1
    assert read["devices"]["mocap"] == {
        **read["devices"]["mocap"],
        "state": "ready",
        "detail": "server unreachable for 12 s",
    }

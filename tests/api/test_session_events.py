"""The devices' side of a session: the scale's exercise events, the robot's command, the log."""

from __future__ import annotations

import itertools
import json
import time
from datetime import UTC, datetime, timedelta

from app.adaptation.scripts import INTROVERT_STYLES


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def counted(session) -> list[dict]:
    return [e["data"] for e in session.events() if e["type"] == "exercise_counted"]


def post(session, events, headers=None):
    return session.client.post(
        session.url("/exercise-events"),
        headers=session.scale if headers is None else headers,
        json={"events": events},
    )


def test_exercise_events_need_the_sessions_scale_token(alice, make_patient, make_session):
    patient = make_patient()
    session = make_session(patient, clock="simulated")
    other = make_session(patient, clock="simulated")
    for s in (session, other):
        s.control("start", at=s.at(0))
    one = [session.event("e1", 5)]
    # A cookie-signed POST must prove it is the dashboard's (see test_csrf.py): no cookie.
    session.client.cookies.clear()
    refused = [
        ({}, 401, "scale token"),
        (session.robot, 403, f"session {session.id}'s scale token"),
        (other.scale, 403, f"session {session.id}'s scale token"),
        (alice, 403, "scale token"),
        (bearer("not-a-token"), 403, "scale token"),
    ]
    for headers, status, message in refused:
        response = post(session, one, headers)
        assert response.status_code == status, (headers, response.text)
        assert message in response.json()["detail"]
    assert session.read()["exercise_total"] == 0
    assert counted(session) == []
    # The other session's own token counts only there.
    assert post(other, [other.event("e1", 5)]).status_code == 200
    assert other.read()["exercise_total"] == 1
    assert session.read()["exercise_total"] == 0
    accepted = post(session, one)
    assert accepted.status_code == 200
    assert accepted.json() == {"results": [{"id": "e1", "status": "accepted", "reason": None}],
                               "exercise_total": 1}  # fmt: skip
    # The robot's command takes the robot token or a clinician, nothing else.
    url = session.url("/robot-command")
    client = session.client
    client.cookies.clear()  # signing in left a clinician's cookie on the test client
    assert client.get(url).status_code == 401
    assert client.get(url, headers=session.scale).status_code == 403
    assert client.get(url, headers=other.robot).status_code == 403
    assert client.get(url, headers=session.robot).status_code == 200
    assert client.get(url, headers=alice).json() == session.command()


def test_a_retried_event_is_a_duplicate_and_counted_once(running):
    s = running
    first = s.exercises(s.event("e1", 2), s.event("e2", 4, count=3, weight_grams=12.5))
    assert [r["status"] for r in first["results"]] == ["accepted", "accepted"]
    assert first["exercise_total"] == 4
    again = s.exercises(s.event("e1", 2), s.event("e2", 4, count=3, weight_grams=12.5))
    assert [(r["id"], r["status"]) for r in again["results"]] == [
        ("e1", "duplicate"),
        ("e2", "duplicate"),
    ]
    assert again["exercise_total"] == 4
    mixed = s.exercises(s.event("e2", 4, count=3, weight_grams=12.5), s.event("e3", 6))
    assert [r["status"] for r in mixed["results"]] == ["duplicate", "accepted"]
    # Twice in one batch counts once too.
    twice = s.exercises(s.event("e4", 8), s.event("e4", 8))
    assert [r["status"] for r in twice["results"]] == ["accepted", "duplicate"]
    # A retry that arrives after the window closed is still a duplicate, not an error.
    s.clock(45)
    late = s.exercises(s.event("e1", 2))
    assert late["results"][0]["status"] == "duplicate"
    assert late["exercise_total"] == 6
    assert [(c["count"], c["window"]) for c in counted(s)] == [(1, 0), (3, 0), (1, 0), (1, 0)]
    assert s.read()["windows"][0]["exercises"] == 6


def test_an_id_sent_with_another_body_is_409_and_nothing_of_that_request_is_stored(running):
    s = running
    s.exercises(s.event("e1", 5))
    before = s.events()
    conflicting = [
        # The new event comes first in time, so it would be counted before the conflict.
        [s.event("e1", 7), s.event("e2", 6)],
        [s.event("e2", 6), s.event("e1", 5, count=2)],
        [s.event("e2", 6), s.event("e1", 5, weight_grams=3.0)],
        [s.event("e2", 6), s.event("e3", 8), s.event("e3", 9)],
    ]
    for events in conflicting:
        response = post(s, events)
        assert response.status_code == 409, response.text
        assert "different body" in response.json()["detail"]
        assert s.events() == before
        assert s.read()["exercise_total"] == 1
    assert "'e1'" in post(s, conflicting[0]).json()["detail"]
    # So the new events were never received: they count when sent on their own.
    results = s.exercises(s.event("e2", 6), s.event("e3", 8))["results"]
    assert [r["status"] for r in results] == ["accepted", "accepted"]
    assert s.read()["exercise_total"] == 3


def test_bad_exercise_events_are_422_naming_the_field(running):
    s = running
    good = s.event("e1", 5)
    cases = [
        ({"events": [{**good, "colour": "red"}]}, "events.0.colour"),
        ({"events": [{**good, "count": 0}]}, "events.0.count"),
        ({"events": [{**good, "count": 51}]}, "events.0.count"),
        ({"events": [good, {**good, "id": "e2", "occurred_at": "2025-03-03T09:00:05"}]},
         "events.1.occurred_at"),
        ({"events": [{**good, "occurred_at": "yesterday"}]}, "events.0.occurred_at"),
        ({"events": [{**good, "id": "e 1"}]}, "events.0.id"),
        ({"events": [{"occurred_at": good["occurred_at"]}]}, "events.0.id"),
        ({"events": [{**good, "weight_grams": "heavy"}]}, "events.0.weight_grams"),
        ({"events": []}, "events"),
        ({"event": [good]}, "event"),
    ]  # fmt: skip
    for body, field in cases:
        response = s.client.post(s.url("/exercise-events"), headers=s.scale, json=body)
        assert response.status_code == 422, (body, response.text)
        assert f"{field}:" in response.json()["detail"], (body, response.json())
    assert s.read()["exercise_total"] == 0
    assert counted(s) == []


def test_events_before_the_start_or_while_paused_are_rejected_and_not_counted(simulated):
    s = simulated
    early = s.exercises(s.event("e1", 1))
    assert early["results"][0]["status"] == "rejected"
    assert "created" in early["results"][0]["reason"]
    assert early["exercise_total"] == 0
    s.control("start", at=s.at(0))
    assert s.exercises(s.event("e2", 5))["results"][0]["status"] == "accepted"
    s.control("pause", at=s.at(10))
    paused = s.exercises(s.event("e3", 12, count=4))
    assert paused["results"][0]["status"] == "rejected"
    assert "paused" in paused["results"][0]["reason"]
    assert paused["exercise_total"] == 1
    s.control("resume", at=s.at(20))
    # A rejected event was not received: the same id counts once the session runs again.
    resumed = s.exercises(s.event("e3", 25, count=4), s.event("e1", 26))
    assert [r["status"] for r in resumed["results"]] == ["accepted", "accepted"]
    assert resumed["exercise_total"] == 6
    assert [c["count"] for c in counted(s)] == [1, 4, 1]
    assert s.read()["window"]["exercises"] == 6


def test_a_simulated_event_before_the_sessions_clock_is_409(running):
    s = running
    s.exercises(s.event("e1", 20))
    s.clock(40)
    before = s.events()
    for events in ([s.event("e2", 35)], [s.event("e3", 45), s.event("e2", 39)]):
        response = post(s, events)
        assert response.status_code == 409, response.text
        assert "backwards" in response.json()["detail"]
    assert s.events() == before
    assert s.read()["exercise_total"] == 1
    assert s.exercises(s.event("e2", 40))["results"][0]["status"] == "accepted"


def test_live_events_must_not_be_ahead_of_the_servers_clock_and_late_ones_count_now(
    make_patient, make_session
):
    s = make_session(make_patient(), clock="live")
    started = datetime.fromisoformat(s.control("start")["started_at"])

    def live(key: str, offset: float, count: int = 1) -> dict:
        when = datetime.now(UTC) + timedelta(seconds=offset)
        return {"id": key, "occurred_at": when.isoformat(), "count": count}

    response = post(s, [live("far", 3600)])
    assert response.status_code == 422, response.text
    detail = response.json()["detail"]
    assert "'far'" in detail and "ahead of the server's clock" in detail
    before = s.exercises(live("early", -3600))["results"][0]
    assert before["status"] == "rejected" and "before the session started" in before["reason"]
    assert s.read()["exercise_total"] == 0
    now = s.exercises(live("e1", 0))
    assert now["results"][0]["status"] == "accepted"
    # Behind the session's clock but after its start (a bridge's spool after an outage):
    # counted all the same, in the window running now.
    late = {
        "id": "e2",
        "occurred_at": (started + timedelta(milliseconds=1)).isoformat(),
        "count": 2,
    }
    result = s.exercises(late)
    assert result["results"][0]["status"] == "accepted"
    assert result["exercise_total"] == 3
    entries = counted(s)
    assert [e["count"] for e in entries] == [1, 2]
    assert datetime.fromisoformat(entries[1]["occurred_at"]) == datetime.fromisoformat(
        late["occurred_at"]
    )
    assert entries[1]["window"] == 0
    assert s.read()["window"]["exercises"] == 3


def test_the_robot_command_says_what_to_do_and_its_version_follows_the_behaviour(running):
    s = running
    names = ["style", "distance", "speed"]
    seen = []
    for window in range(13):
        command = s.command()
        assert command["status"] == "running"
        assert command["session_id"] == s.id
        assert [p["name"] for p in command["parameters"]] == names
        for p in command["parameters"]:
            assert set(p) == {"name", "level", "label", "value", "unit"}
            assert isinstance(p["level"], int) and p["level"] >= 1
        style = command["parameters"][0]
        assert style["label"] == list(INTROVERT_STYLES)[style["level"] - 1]
        assert command["script"] == list(INTROVERT_STYLES[style["label"]])
        distance = command["parameters"][1]
        assert distance["label"] == f"{distance['value']:g} m"
        assert isinstance(command["trial"], bool) and isinstance(command["adapting"], bool)
        read = s.read()
        assert read["behaviour_version"] == command["version"]
        assert read["behaviour"] == command["parameters"]
        seen.append((command["version"], s.levels(command["parameters"])))
        if window == 12:
            break
        # The pgrl learner scores each trial by the exercises: make some behaviours better.
        start, count = window * 30, 1 + (window * 7) % 5
        s.exercises(*[s.event(f"w{window}-{i}", start + 1 + i) for i in range(count)])
        s.clock(start + 30)
    changes = [e["data"] for e in s.events() if e["type"] == "behaviour_changed"]
    assert [c["version"] for c in changes] == list(range(1, len(changes) + 1))
    assert len(changes) > 2, "pgrl tries other behaviours in its first windows"
    versions = {c["version"]: c["behaviour"] for c in changes}
    assert all(behaviour == versions[version] for version, behaviour in seen)
    for (version, behaviour), (next_version, next_behaviour) in itertools.pairwise(seen):
        assert (version != next_version) == (behaviour != next_behaviour)
    # The robot saw every change, and each window ran what the robot was told.
    assert sorted({v for v, _ in seen}) == [c["version"] for c in changes]
    assert [w["behaviour"] for w in s.read()["windows"]] == [b for _, b in seen[:12]]


def test_device_tokens_expire_when_the_session_ends(alice, make_patient, make_session):
    patient = make_patient()
    for end in ("stop", "abort"):
        s = make_session(patient, clock="simulated")
        s.control("start", at=s.at(0))
        assert s.exercises(s.event("e1", 1))["exercise_total"] == 1
        s.control(end, at=s.at(10))
        response = post(s, [s.event("e2", 11)])
        assert response.status_code == 401
        assert "expired" in response.json()["detail"]
        command = s.client.get(s.url("/robot-command"), headers=s.robot)
        assert command.status_code == 401
        assert "expired" in command.json()["detail"]
        # The clinician still reads what the robot did last.
        status = {"stop": "finished", "abort": "aborted"}[end]
        last = s.client.get(s.url("/robot-command"), headers=alice)
        assert last.status_code == 200 and last.json()["status"] == status
        assert s.read()["exercise_total"] == 1


def test_the_log_reads_after_a_sequence_number_in_order(running):
    s = running
    s.exercises(s.event("e1", 3), s.event("e2", 10))
    s.clock(65)
    s.control("notes", expect=201, text="patient asked for water")
    s.control("pause", at=s.at(70))
    log = s.events()
    seqs = [e["seq"] for e in log]
    assert seqs == list(range(1, len(log) + 1))
    assert s.read()["last_seq"] == len(log)
    assert log[0]["type"] == "created" and log[-1]["type"] == "paused"
    assert {"started", "exercise_counted", "window_closed", "note"} <= {e["type"] for e in log}
    for after in (0, 1, 4, len(log) - 1, len(log), len(log) + 5):
        assert s.events(after=after) == log[after:]
    limited = s.client.get(s.url("/events"), headers=s.clinician, params={"after": 2, "limit": 3})
    assert limited.json() == log[2:5]
    bad = s.client.get(s.url("/events"), headers=s.clinician, params={"after": -1})
    assert bad.status_code == 422 and "after" in bad.json()["detail"]


def read_stream(lines, until_seq: int, deadline: float) -> list[dict]:
    """Parse Server-Sent Events from ``lines`` until the entry ``until_seq`` arrives."""
    received, current = [], {}
    for line in lines:
        assert time.monotonic() < deadline, f"the stream stopped at {received[-1:]}"
        if line.startswith(("id:", "event:", "data:")):
            key, _, value = line.partition(":")
            current[key] = value.strip()
        elif line == "" and current:
            received.append(current)
            current = {}
            if int(received[-1]["id"]) >= until_seq:
                return received
    raise AssertionError(f"the stream ended after {received[-1:]}")


def test_the_stream_sends_the_log_live_and_resumes_after_the_last_event_id(running):
    s = running
    s.exercises(s.event("e1", 3), s.event("e2", 10))
    log = s.events()
    last = log[-1]["seq"]
    url = s.url("/stream")
    with s.client.stream("GET", url, headers=s.clinician) as response:
        assert response.status_code == 200
        assert response.headers["content-type"].startswith("text/event-stream")
        deadline = time.monotonic() + 10
        lines = response.iter_lines()
        received = read_stream(lines, last, deadline)
        assert [int(e["id"]) for e in received] == [e["seq"] for e in log]
        assert [e["event"] for e in received] == [e["type"] for e in log]
        assert [json.loads(e["data"]) for e in received] == log
        # New entries arrive while the stream is open.
        s.exercises(s.event("e3", 12))
        pushed = read_stream(lines, last + 1, deadline)
        assert [int(e["id"]) for e in pushed] == [last + 1]
        assert json.loads(pushed[0]["data"])["type"] == "exercise_counted"
    log = s.events()
    for headers, params in (({"Last-Event-ID": "2"}, {}), ({}, {"after": 2})):
        with s.client.stream(
            "GET", url, headers={**s.clinician, **headers}, params=params
        ) as response:
            resumed = read_stream(response.iter_lines(), len(log), time.monotonic() + 10)
        assert [int(e["id"]) for e in resumed] == list(range(3, len(log) + 1))
        assert [json.loads(e["data"]) for e in resumed] == log[2:]

"""Creating sessions and their lifecycle, as a clinician sees them through the API."""

from __future__ import annotations

from sqlalchemy import select

from app.sessions.models import SessionEvent, TherapySession


def test_a_session_needs_the_patients_intake(client, alice, make_patient):
    patient = make_patient("P-0042", personality=None)
    response = client.post(
        "/api/sessions", headers=alice, json={"patient_id": patient, "protocol": "tapus-exp1"}
    )
    assert response.status_code == 409
    assert "P-0042" in response.json()["detail"]
    assert "intake" in response.json()["detail"]
    assert client.get("/api/sessions", headers=alice).json()["items"] == []


def test_the_newest_intake_picks_the_parameter_set(make_patient, make_session, record_intake):
    patient = make_patient("P-0007", personality="introvert")
    expected = {
        "introvert": (["1.2 m", "1.7 m", "2.2 m"], [1.2, 1.7, 2.2], [0.1, 0.15, 0.2]),
        "extrovert": (["0.7 m", "1.2 m", "1.7 m"], [0.7, 1.2, 1.7], [0.1, 0.2, 0.3]),
    }
    for personality in ("introvert", "extrovert"):
        if personality == "extrovert":
            record_intake(patient, "extrovert")
        session = make_session(patient, clock="simulated")
        assert session.created["personality"] == personality
        session.control("start", at=session.at(0))
        labels, distances, speeds = [], [], []
        for level in (1, 2, 3):
            session.control("override", parameters={"distance": level, "speed": level})
            command = session.command()
            assert command["personality"] == personality
            distance, speed = command["parameters"][1], command["parameters"][2]
            assert (distance["name"], distance["level"], distance["unit"]) == (
                "distance",
                level,
                "m",
            )
            assert (speed["name"], speed["level"], speed["unit"]) == ("speed", level, "m/s")
            labels.append(distance["label"])
            distances.append(distance["value"])
            speeds.append(speed["value"])
        assert (labels, distances, speeds) == expected[personality]


def test_defaults_are_a_15_minute_session_of_30_second_windows_with_the_auto_gate(
    client, alice, make_patient, make_session
):
    session = make_session(make_patient(), clock="simulated")
    body = session.created
    assert body["status"] == "created"
    assert body["learner"] == "thompson"
    settings = body["settings"]
    assert settings["session_minutes"] == 15
    assert settings["window_seconds"] == 30
    assert settings["gate"] == "auto"
    assert settings["threshold"] is None
    assert isinstance(settings["seed"], int)
    assert body["session_seconds"] == 900
    assert body["window"] is None
    started = session.control("start", at=session.at(0))
    assert started["status"] == "running"
    assert started["window"]["index"] == 0
    assert (started["window"]["start"], started["window"]["end"]) == (0, 30)
    assert started["window"]["ends_at"].replace("Z", "+00:00") == session.at(30)
    assert started["adapting"] is True
    # A session created without saying which clock follows the server's.
    live = make_session(make_patient("P-0002"))
    assert live.created["clock"] == "live"


def test_unknown_protocol_or_learner_is_422_listing_the_choices(client, alice, make_patient):
    patient = make_patient()
    cases = [
        ({"protocol": "tapus-exp3"}, "tapus-exp3", ["tapus-exp1", "tapus-exp2"]),
        ({"protocol": "tapus-exp1", "learner": "greedy"}, "greedy", ["pgrl", "thompson"]),
        ({"protocol": "tapus-exp1", "learner": "oracle"}, "oracle", []),
    ]
    for body, named, choices in cases:
        response = client.post("/api/sessions", headers=alice, json={"patient_id": patient, **body})
        assert response.status_code == 422, body
        detail = response.json()["detail"]
        assert named in detail
        for choice in choices:
            assert choice in detail, (body, detail)
    assert client.get("/api/sessions", headers=alice).json()["items"] == []


def test_bad_settings_are_422_naming_the_field(client, alice, make_patient):
    patient = make_patient()
    full = {"style": 1, "distance": 1, "speed": 1}
    cases = [
        ("thompson", {"gate": "fixed"}, "threshold"),
        ("thompson", {"threshold": 12}, "threshold"),
        ("thompson", {"gate": "sometimes"}, "settings.gate"),
        ("thompson", {"perturbations": 3}, "perturbations"),
        ("thompson", {"eta": 1.0}, "eta"),
        ("pgrl", {"gentle": True}, "gentle"),
        ("thompson", {"windows": 30}, "settings.windows"),
        ("thompson", {"window_seconds": 2}, "settings.window_seconds"),
        ("thompson", {"session_minutes": 0}, "settings.session_minutes"),
        ("thompson", {"start": {**full, "volume": 2}}, "volume"),
        ("thompson", {"start": {**full, "style": 9}}, "style: level 9"),
    ]
    for learner, settings, field in cases:
        response = client.post(
            "/api/sessions",
            headers=alice,
            json={
                "patient_id": patient,
                "protocol": "tapus-exp1",
                "learner": learner,
                "settings": settings,
            },
        )
        assert response.status_code == 422, (settings, response.text)
        assert field in response.json()["detail"], (settings, response.json())
    assert client.get("/api/sessions", headers=alice).json()["items"] == []
    # The same settings made right are taken; learner 'fixed' runs the start behaviour.
    fixed = {"gate": "fixed", "threshold": 12, "start": {**full, "style": 4}}
    response = client.post(
        "/api/sessions",
        headers=alice,
        json={
            "patient_id": patient,
            "protocol": "tapus-exp1",
            "learner": "fixed",
            "settings": fixed,
        },
    )
    assert response.status_code == 201, response.text
    behaviour = {p["name"]: p["level"] for p in response.json()["behaviour"]}
    assert behaviour == {"style": 4, "distance": 1, "speed": 1}
    assert response.json()["settings"]["threshold"] == 12


def test_device_tokens_are_shown_once_and_stored_hashed(app, client, alice, make_patient):
    patient = make_patient()
    response = client.post(
        "/api/sessions", headers=alice, json={"patient_id": patient, "protocol": "tapus-exp2"}
    )
    assert response.status_code == 201
    created = response.json()
    scale, robot = created["scale_token"], created["robot_token"]
    assert len(scale) >= 32 and len(robot) >= 32 and scale != robot
    read = client.get(f"/api/sessions/{created['id']}", headers=alice).json()
    assert "scale_token" not in read and "robot_token" not in read
    for answer in (created, read):  # when each answer was made
        del answer["devices"]["checked_at"]
    assert {k: v for k, v in created.items() if not k.endswith("_token")} == read
    listed = client.get("/api/sessions", headers=alice).json()["items"]
    assert [s["id"] for s in listed] == [created["id"]]
    assert "scale_token" not in listed[0] and "robot_token" not in listed[0]
    events = client.get(f"/api/sessions/{created['id']}/events", headers=alice).json()
    assert scale not in str(events) and robot not in str(events)
    with app.state.sessionmaker() as db:
        rows = db.execute(select(TherapySession.__table__)).all()
        log = db.execute(select(SessionEvent.__table__)).all()
    assert len(rows) == 1
    stored = str(rows) + str(log)
    assert scale not in stored and robot not in stored
    # Yet the stored hash recognises the robot's token.
    command = client.get(
        f"/api/sessions/{created['id']}/robot-command",
        headers={"Authorization": f"Bearer {robot}"},
    )
    assert command.status_code == 200


def test_another_clinicians_session_is_not_found_but_an_admin_sees_it(
    client, alice, bob, admin, make_patient, make_session
):
    session = make_session(make_patient(), clock="simulated")
    url = session.url()
    posts = {
        "start": {"at": session.at(0)},
        "pause": {"at": session.at(1)},
        "resume": {"at": session.at(1)},
        "stop": {"at": session.at(1)},
        "abort": {},
        "freeze": {"at": session.at(1)},
        "unfreeze": {"at": session.at(1)},
        "override": {"parameters": {"style": 2}},
        "notes": {"text": "bob was here"},
        "survey": {"preferred": {"style": 1, "distance": 1, "speed": 1}},
        "clock": {"now": session.at(1)},
    }
    for action, body in posts.items():
        response = client.post(f"{url}/{action}", headers=bob, json=body)
        assert response.status_code == 404, (action, response.text)
        assert "not found" in response.json()["detail"]
    for path in ("", "/events", "/timeline", "/verify", "/robot-command", "/stream"):
        response = client.get(f"{url}{path}", headers=bob)
        assert response.status_code == 404, (path, response.text)
    assert client.delete(f"{url}/override", headers=bob).status_code == 404
    assert client.get("/api/sessions", headers=bob).json()["items"] == []
    # Nothing bob sent reached the session.
    assert session.read()["status"] == "created"
    assert [e["type"] for e in session.events()] == ["created"]
    # An admin sees and controls it.
    assert client.get(url, headers=admin).status_code == 200
    assert [s["id"] for s in client.get("/api/sessions", headers=admin).json()["items"]] == [
        session.id
    ]
    started = client.post(f"{url}/start", headers=admin, json={"at": session.at(0)})
    assert started.status_code == 200
    assert started.json()["status"] == "running"


def test_the_lifecycle_runs_created_running_paused_finished(make_patient, make_session):
    session = make_session(make_patient(), clock="simulated")
    assert session.created["status"] == "created"
    assert session.control("start", at=session.at(0))["status"] == "running"
    assert session.control("pause", at=session.at(10))["status"] == "paused"
    assert session.control("resume", at=session.at(20))["status"] == "running"
    assert session.control("pause", at=session.at(25))["status"] == "paused"
    assert session.control("resume", at=session.at(40))["status"] == "running"
    stopped = session.control("stop", at=session.at(50), reason="patient tired")
    assert stopped["status"] == "finished"
    # 10 + 5 + 10 seconds ran; the pauses do not count.
    assert stopped["active_seconds"] == 25
    types = [e["type"] for e in session.events()]
    assert types[:2] == ["created", "started"]
    inputs = [t for t in types if t in ("started", "paused", "resumed", "stopped")]
    assert inputs == ["started", "paused", "resumed", "paused", "resumed", "stopped"]
    assert session.events()[-1]["data"]["reason"] == "patient tired"


def test_abort_ends_a_session_from_any_state_that_has_not_ended(make_patient, make_session):
    patient = make_patient()
    for steps in ([], ["start"], ["start", "pause"]):
        session = make_session(patient)
        for step in steps:
            session.control(step)
        aborted = session.control("abort", reason="fire alarm")
        assert aborted["status"] == "aborted"
        assert session.events()[-1]["type"] == "aborted"
        assert session.events()[-1]["data"]["reason"] == "fire alarm"
        again = session.control("abort", expect=409)
        assert "aborted" in again["detail"]
    finished = make_session(patient)
    finished.control("start")
    finished.control("stop")
    assert "finished" in finished.control("abort", expect=409)["detail"]
    assert finished.read()["status"] == "finished"


def test_wrong_transitions_are_409_saying_the_current_status(make_patient, make_session):
    session = make_session(make_patient())
    refused = {
        "created": ["pause", "resume", "stop", "freeze"],
        "running": ["start", "resume"],
        "paused": ["start", "pause"],
        "finished": ["start", "pause", "resume", "stop", "abort", "freeze"],
    }
    moves = {"running": "start", "paused": "pause", "finished": "stop"}
    for status, actions in refused.items():
        if status in moves:
            assert session.control(moves[status])["status"] == status
        last_seq = session.read()["last_seq"]
        for action in actions:
            detail = session.control(action, expect=409)["detail"]
            assert f"the session is {status}" in detail, (status, action, detail)
        assert session.read()["status"] == status
        assert session.read()["last_seq"] == last_seq


def test_live_sessions_refuse_at_and_simulated_ones_need_it(make_patient, make_session):
    patient = make_patient()
    live = make_session(patient, clock="live")
    for action in ("start", "stop"):
        detail = live.control(action, expect=422, at=live.at(0))["detail"]
        assert "'at'" in detail
    assert live.read()["status"] == "created"
    live.control("start")
    assert "'at'" in live.control("pause", expect=422, at=live.at(0))["detail"]
    assert live.read()["status"] == "running"

    simulated = make_session(patient, clock="simulated")
    assert "'at'" in simulated.control("start", expect=422)["detail"]
    assert simulated.read()["status"] == "created"
    started = simulated.control("start", at=simulated.at(0))
    assert started["started_at"].replace("Z", "+00:00") == simulated.at(0)
    # A stop without a time ends a simulated session where its clock is (issue 15).
    stopped = simulated.control("stop")
    assert stopped["status"] == "finished"
    assert stopped["clock_time"].replace("Z", "+00:00") == simulated.at(0)

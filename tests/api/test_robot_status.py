"""The robot's status and the devices' readiness a clinician sees before and during a session."""

from __future__ import annotations

import json
import time
from datetime import datetime, timedelta

import pytest
from sqlalchemy import select
from test_session_events import read_stream

from app.db import utcnow
from app.sessions import device_health, robot_status, views
from app.sessions.models import TherapySession
from app.sessions.robot_status import RobotStatusIn
from app.sessions.schemas import ScaleHealthIn


def tell(session, expect: int = 204, headers=None, **body):
    """The robot posts its status (command_version 0, healthy, unless given)."""
    body = {"command_version": 0, "healthy": True, **body}
    response = session.client.post(
        session.url("/robot-status"),
        headers=session.robot if headers is None else headers,
        json=body,
    )
    assert response.status_code == expect, response.text
    return response


def devices(session):
    return session.read()["devices"]


def reports(session):
    return [e for e in session.events() if e["type"] == "robot_status"]


def read_later(app, session, seconds: float):
    """GET /api/sessions/{id} as it would answer ``seconds`` of server time from now."""
    with app.state.sessionmaker() as db:
        row = db.get(TherapySession, session.id)
        return views.session_read(db, row, now=utcnow() + timedelta(seconds=seconds))


def test_a_new_session_has_neither_device_yet(simulated):
    before = utcnow()
    read = devices(simulated)
    assert before <= datetime.fromisoformat(read.pop("checked_at")) <= utcnow()
    assert read == {
        "robot": {"state": "missing", "last_seen": None, "command_version": None, "detail": None},
        "scale": {"state": "missing", "last_seen": None, "detail": None},
        "mocap": None,  # a session not scored by motion capture has none
    }


def test_the_robot_is_ready_before_the_start_and_behind_until_it_confirms(simulated):
    s = simulated
    before = utcnow()
    tell(s, command_version=s.command()["version"])
    robot = devices(s)["robot"]
    assert robot["state"] == "ready" and robot["command_version"] == 0
    assert before <= datetime.fromisoformat(robot["last_seen"]) <= utcnow()

    s.control("start", at=s.at(0))
    assert s.command()["version"] == 1
    assert devices(s)["robot"]["state"] == "behind"  # still doing what it did before
    tell(s, command_version=1)
    assert devices(s)["robot"]["state"] == "ready"

    tell(s, command_version=1, healthy=False, detail="left arm stalled")
    robot = devices(s)["robot"]
    assert (robot["state"], robot["detail"]) == ("unhealthy", "left arm stalled")


def test_the_robot_goes_missing_after_15_seconds_of_silence(app, simulated):
    tell(simulated)
    assert read_later(app, simulated, 14)["devices"]["robot"]["state"] == "ready"
    later = read_later(app, simulated, 16)["devices"]["robot"]
    assert later["state"] == "missing"
    assert later["last_seen"] == datetime.fromisoformat(devices(simulated)["robot"]["last_seen"])
    assert later["command_version"] == 0  # what it said last, still shown


def test_the_log_keeps_a_report_only_when_it_changes_or_every_30_seconds(app, running):
    s = running
    for _ in range(3):
        tell(s, command_version=1)
    tell(s, command_version=1, healthy=False, detail="battery 5%")
    tell(s, command_version=1, healthy=False, detail="battery 5%")
    assert [e["data"] for e in reports(s)] == [
        {"command_version": 1, "healthy": True, "detail": None},
        {"command_version": 1, "healthy": False, "detail": "battery 5%"},
    ]
    same = RobotStatusIn(command_version=1, healthy=False, detail="battery 5%")
    for seconds, logged in ((20, False), (31, True)):
        with app.state.sessionmaker() as db, db.begin():
            row = db.scalar(select(TherapySession).where(TherapySession.id == s.id))
            now = utcnow() + timedelta(seconds=seconds)
            assert robot_status.report(db, session=row, body=same, now=now) is logged
    assert len(reports(s)) == 3
    # Records, not inputs the robot's behaviour depends on: the log still replays exactly.
    verify = s.client.get(s.url("/verify"), headers=s.clinician).json()
    assert verify["consistent"], verify


def test_a_simulated_sessions_report_is_at_its_clock_or_the_time_given(running):
    s = running
    s.clock(40)
    tell(s, command_version=1)
    tell(s, command_version=1, healthy=False, at=s.at(45))
    times = [datetime.fromisoformat(e["at"]) for e in reports(s)]
    assert times == [datetime.fromisoformat(s.at(40)), datetime.fromisoformat(s.at(45))]


def test_a_live_session_takes_the_servers_time(make_patient, make_session):
    live = make_session(make_patient())
    response = tell(live, expect=422, at=live.at(0))
    assert "leave out 'at'" in response.json()["detail"]
    before = utcnow()
    tell(live)
    (entry,) = reports(live)
    assert before <= datetime.fromisoformat(entry["at"]) <= utcnow()


@pytest.mark.parametrize(
    ("body", "says"),
    [
        ({"healthy": True}, "command_version"),
        ({"command_version": "1", "healthy": True}, "command_version"),
        ({"command_version": -1, "healthy": True}, "command_version"),
        ({"command_version": 0, "healthy": "yes"}, "healthy"),
        ({"command_version": 0, "healthy": True, "detail": "x" * 501}, "detail"),
        ({"command_version": 0, "healthy": True, "battery": 80}, "battery"),
        ({"command_version": 7, "healthy": True}, "ahead of the session's command"),
    ],
)
def test_a_bad_report_is_422_naming_what_is_wrong(running, body, says):
    response = running.client.post(running.url("/robot-status"), headers=running.robot, json=body)
    assert response.status_code == 422, response.text
    assert says in response.json()["detail"]
    assert reports(running) == []


def test_only_the_robots_own_token_reports_and_not_after_the_end(running):
    s = running
    s.client.cookies.clear()  # a device holds no sign-in cookie
    tell(s, expect=403, headers=s.scale)
    assert "robot token" in tell(s, expect=401, headers={}).json()["detail"]
    s.control("stop", at=s.at(20))
    assert "expired" in tell(s, expect=401).json()["detail"]
    assert reports(s) == []


def test_the_scale_is_ready_while_it_reports_and_unhealthy_when_it_cannot_count(app, running):
    s = running

    def health(**body):
        response = s.client.post(s.url("/scale-health"), headers=s.scale, json=body)
        assert response.status_code == 204, response.text
        return devices(s)["scale"]

    ok = health(status="ok")
    assert (ok["state"], ok["detail"]) == ("ready", None)
    warned = health(status="warning", problems=["2 event(s) held for a clinician"])
    assert (warned["state"], warned["detail"]) == ("ready", "2 event(s) held for a clinician")
    failed = health(status="error", problems=["scale silent for 12 s", "unit is lb"])
    assert (failed["state"], failed["detail"]) == (
        "unhealthy",
        "scale silent for 12 s; unit is lb",
    )
    assert read_later(app, s, 16)["devices"]["scale"]["state"] == "missing"
    # An exercise is the scale speaking too.
    heard = datetime.fromisoformat(ok["last_seen"])
    s.exercises(s.event("e1", 5))
    assert datetime.fromisoformat(devices(s)["scale"]["last_seen"]) > heard


def scale_reports(session):
    return [e["data"] for e in session.events() if e["type"] == "scale_health"]


def test_the_log_keeps_the_scales_health_when_it_changes_or_every_30_seconds(app, running):
    s = running
    for grams, seconds in ((12.4, 0.2), (19.0, 0.4), (19.0, 1.3)):
        body = {"status": "ok", "last_reading_grams": grams, "seconds_since_reading": seconds}
        response = s.client.post(s.url("/scale-health"), headers=s.scale, json=body)
        assert response.status_code == 204, response.text
    warned = {"status": "warning", "problems": ["1 event(s) held"], "held": 1}
    s.client.post(s.url("/scale-health"), headers=s.scale, json=warned)
    assert [(h["status"], h["last_reading_grams"]) for h in scale_reports(s)] == [
        ("ok", 12.4),
        ("warning", None),
    ]
    same = ScaleHealthIn(**warned)
    for seconds, logged in ((20, False), (31, True)):
        with app.state.sessionmaker() as db, db.begin():
            row = db.scalar(select(TherapySession).where(TherapySession.id == s.id))
            now = utcnow() + timedelta(seconds=seconds)
            assert (
                device_health.report(db, session=row, device="scale", body=same, now=now) is logged
            )
    assert len(scale_reports(s)) == 3
    verify = s.client.get(s.url("/verify"), headers=s.clinician).json()
    assert verify["consistent"], verify


def test_a_quiet_healthy_scale_stays_ready_between_the_entries_the_log_keeps(app, running):
    s = running
    ok = ScaleHealthIn(status="ok")
    for seconds in (0, 10, 20):  # a bridge reporting every 10 s, its health unchanged
        with app.state.sessionmaker() as db, db.begin():
            row = db.scalar(select(TherapySession).where(TherapySession.id == s.id))
            device_health.report(
                db, session=row, device="scale", body=ok, now=utcnow() + timedelta(seconds=seconds)
            )
    assert len(scale_reports(s)) == 1
    assert read_later(app, s, 30)["devices"]["scale"]["state"] == "ready"
    assert read_later(app, s, 36)["devices"]["scale"]["state"] == "missing"


def test_the_stream_delivers_a_change_of_the_robots_status(running):
    s = running
    last = s.read()["last_seq"]
    with s.client.stream("GET", s.url("/stream"), headers=s.clinician) as response:
        deadline = time.monotonic() + 10
        lines = response.iter_lines()
        read_stream(lines, last, deadline)
        tell(s, command_version=1, healthy=False, detail="speech off")
        (pushed,) = read_stream(lines, last + 1, deadline)
    assert pushed["event"] == "robot_status"
    assert json.loads(pushed["data"])["data"] == {
        "command_version": 1,
        "healthy": False,
        "detail": "speech off",
    }

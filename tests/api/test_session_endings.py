"""Entry types from the one definition, reasons for an ending, and controls that keep time."""

from datetime import timedelta

from test_live_sessions import live_session

from app.db import utcnow
from app.sessions.service import tick_live_sessions


def test_every_entry_type_is_listed_with_who_sends_it(client, alice, running):
    response = client.get("/api/event-types", headers=alice)
    assert response.status_code == 200
    items = {item["type"]: item for item in response.json()["items"]}
    assert items["stopped"] == {
        "type": "stopped",
        "label": "Stopped",
        "sent_by": "clinician",
        "ends_session": True,
        "marks_timeline": False,
    }
    assert items["exercise_counted"]["sent_by"] == "scale"
    assert items["window_closed"]["sent_by"] == "server"
    assert {t for t, item in items.items() if item["ends_session"]} == {
        "stopped",
        "aborted",
        "finished",
    }
    # Every entry a session logs has a type the list names.
    running.exercises(running.event("e1", 5))
    running.clock(400)
    running.control("pause")
    running.control("stop")
    assert {e["type"] for e in running.events()} <= set(items)


def test_the_list_needs_a_sign_in(client):
    client.cookies.clear()
    assert client.get("/api/event-types").status_code == 401


def test_a_stop_keeps_its_reason_and_the_session_says_it_ended(running):
    before = running.read()
    assert (before["ended"], before["end_reason"]) == (False, None)
    assert running.command()["ended"] is False
    reason = "the patient felt unwell " + "x" * 400
    stopped = running.control("stop", at=running.at(60), reason=reason)
    assert (stopped["status"], stopped["ended"], stopped["end_reason"]) == (
        "finished",
        True,
        reason,
    )
    assert running.events()[-1]["data"]["reason"] == reason
    assert running.read()["end_reason"] == reason
    # The dashboard reads the robot's command too, and sees it has ended.
    command = running.client.get(running.url("/robot-command"), headers=running.clinician)
    assert command.json()["ended"] is True


def test_an_abort_without_a_body_still_works(simulated):
    aborted = simulated.control("abort")
    assert (aborted["status"], aborted["ended"]) == ("aborted", True)
    assert aborted["end_reason"] == "aborted by the clinician"


def test_a_reason_longer_than_500_characters_is_refused(running):
    response = running.client.post(
        running.url("/stop"), headers=running.clinician, json={"reason": "x" * 501}
    )
    assert response.status_code == 422
    assert response.json()["errors"][0]["field"] == "reason"
    assert running.read()["status"] == "running"


def test_a_session_that_reaches_its_length_says_why_it_ended(running):
    running.clock(15 * 60)
    session = running.read()
    assert (session["status"], session["ended"]) == ("finished", True)
    assert session["end_reason"] == "session length reached"


def test_controls_without_a_time_follow_a_simulated_clock_that_moved_on(running):
    # The demo's patient moves the clock with its exercises; the page sends no time.
    running.exercises(running.event("e1", 70))
    paused = running.control("pause")
    assert paused["status"] == "paused"
    assert running.events()[-1]["at"].startswith(running.at(70)[:19])
    assert running.control("resume")["status"] == "running"
    assert running.control("stop")["status"] == "finished"


def test_a_pause_is_not_refused_when_a_live_clock_runs_ahead_of_the_server(app, client, alice):
    session = live_session(client, alice, window_seconds=30)
    # A tick stamped ahead of this server's clock (another worker's) moved the session on.
    ahead = utcnow() + timedelta(seconds=45)
    assert tick_live_sessions(app.state.sessionmaker, now=ahead) == [session["id"]]
    response = client.post(f"/api/sessions/{session['id']}/pause", headers=alice)
    assert response.status_code == 200, response.text
    assert response.json()["status"] == "paused"
    assert response.json()["clock_time"] >= ahead.isoformat()[:19]

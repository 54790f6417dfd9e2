"""Motion capture drives a mitsunaga-proxemics session: each behaviour scored from poses."""

from __future__ import annotations

import itertools
import math
from datetime import UTC, datetime, timedelta

import pytest

from app.adaptation.pose import reward

START = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)  # the simulated sessions' start (conftest)
STARE = {"x": 0.0, "y": 0.0, "heading": 0.0}
ROBOT = {"x": 1000.0, "y": 0.0, "heading": math.pi}


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def frames(start: float, end: float, human=lambda t: STARE, hz: int = 60) -> list[dict]:
    """Frames at ``hz`` from session second ``start`` up to ``end``."""
    first, last = round(start * hz), round(end * hz)
    return [
        {
            "t": (START + timedelta(seconds=k / hz)).isoformat(),
            "human": human(k / hz),
            "robot": ROBOT,
        }
        for k in range(first, last)
    ]


@pytest.fixture
def proxemics(make_patient, make_session):
    s = make_session(
        make_patient(), protocol="mitsunaga-proxemics", learner="pgrl", clock="simulated",
        settings={"seed": 3},
    )  # fmt: skip
    assert s.start == START
    s.control("start", at=s.at(0))
    return s


def post(s, batch_id: str, samples: list[dict], expect: int = 200, token: str | None = None):
    headers = bearer(token or s.created["mocap_token"])
    response = s.client.post(
        s.url("/pose-samples"), headers=headers, json={"batch_id": batch_id, "samples": samples}
    )
    assert response.status_code == expect, response.text
    return response.json()


def stream(s, start: float, end: float, human=lambda t: STARE, prefix: str = "b") -> None:
    """Post the frames second by second, as a capture bridge does."""
    t = start
    while t < end - 1e-9:
        upto = min(t + 1.0, end)
        assert post(s, f"{prefix}-{t:.1f}", frames(t, upto, human))["status"] == "accepted"
        t = upto


def test_behaviours_are_scored_from_the_pose_stream(proxemics):
    s = proxemics
    assert len(s.created["mocap_token"]) > 20
    stream(s, 0.0, 10.0)  # stands still and stares: R = 500
    # Then walks 1 m back (0.1 m/s) while still looking at the robot.
    stream(s, 10.0, 20.0, human=lambda t: {"x": -100.0 * (t - 10.0), "y": 0.0, "heading": 0.0})
    # Then stands where they got to and looks away (90 degrees).
    stream(s, 20.0, 30.5, human=lambda t: {"x": -1000.0, "y": 0.0, "heading": math.pi / 2})
    windows = s.timeline()["windows"]
    assert len(windows) == 3
    first, second, third = windows
    assert first["reward"] == 500.0 and first["movement_mm"] == 0.0
    assert first["gaze_fraction"] == 1.0 and first["told"]
    assert second["movement_mm"] == pytest.approx(1000.0, abs=25.0)
    assert second["gaze_fraction"] == 1.0
    assert second["reward"] == pytest.approx(reward(second["movement_mm"], 1.0))
    assert third["gaze_fraction"] == 0.0 and third["reward"] == pytest.approx(0.0, abs=5.0)
    # The session view carries the same body signals per window.
    read = s.read()["windows"]
    assert read[1]["movement_mm"] == second["movement_mm"]
    assert s.client.get(s.url("/verify"), headers=s.clinician).json()["consistent"] is True


def test_a_batch_is_counted_once_and_an_id_means_one_batch(proxemics):
    s = proxemics
    samples = frames(0.0, 1.0)
    first = post(s, "once", samples)
    assert (first["received"], first["accepted"], first["points"]) == (60, 60, 5)
    seq = s.read()["last_seq"]
    again = post(s, "once", samples)
    assert again["status"] == "duplicate" and again["points"] == 5
    assert s.read()["last_seq"] == seq
    other = post(s, "once", frames(1.0, 2.0), expect=409)
    assert "already received" in other["detail"]
    assert s.read()["last_seq"] == seq


def test_bad_samples_are_refused_with_reasons_and_the_rest_counts(proxemics):
    s = proxemics
    post(s, "ok", frames(0.0, 1.0))
    good = frames(1.0, 2.0)
    bad = [
        *good[:10],
        {**good[10], "human": {"x": 5000.0, "y": 0.0, "heading": 0.0}},  # a glitch
        good[9],  # a frame sent twice
        *good[11:30],
        frames(0.5, 0.6)[0],  # before frames already taken
        *good[30:],
    ]
    result = post(s, "mixed", bad)
    reasons = {r["index"]: r["reason"] for r in result["rejected"]}
    assert set(reasons) == {10, 11, 31}
    assert reasons[10].startswith("impossible jump")
    assert reasons[11].startswith("duplicated time")
    assert reasons[31].startswith("out of order")
    assert result["accepted"] == 59 and result["points"] == 5  # all but the glitch
    at3 = (START + timedelta(seconds=3)).isoformat()
    nan = s.client.post(
        s.url("/pose-samples"),
        headers={**bearer(s.created["mocap_token"]), "Content-Type": "application/json"},
        content=(
            '{"batch_id": "nan", "samples": [{"t": "' + at3 + '", "human": {"x": NaN, '
            '"y": 0, "heading": 0}, "robot": {"x": 1000, "y": 0, "heading": 3.14}}]}'
        ),
        # a JSON body with NaN, as a careless device might send
    )
    assert nan.status_code == 200, nan.text
    assert nan.json()["rejected"][0]["reason"] == "human.x is not a finite number"
    assert s.client.get(s.url("/verify"), headers=s.clinician).json()["consistent"] is True


def test_only_the_sessions_mocap_token_posts_and_a_paused_session_takes_none(
    proxemics, make_patient, make_session
):
    s = proxemics
    assert post(s, "x", frames(0.0, 0.5), expect=403, token=s.created["scale_token"])
    # No mocap token: refused (a signed-in browser's cookie is no device token either).
    assert s.client.post(
        s.url("/pose-samples"), json={"batch_id": "x", "samples": []}
    ).status_code in (401, 403, 422)
    s.control("pause", at=s.at(1))
    paused = post(s, "while-paused", frames(1.0, 2.0))
    assert paused["status"] == "rejected" and "paused" in paused["reason"]
    tapus = make_session(make_patient("P-0002"), clock="simulated")
    assert tapus.created["mocap_token"] is None
    response = s.client.post(
        tapus.url("/pose-samples"),
        headers=bearer("anything"),
        json={"batch_id": "x", "samples": frames(0.0, 0.1)},
    )
    # Answered as any wrong token is: a device token tells no one which sessions exist.
    assert response.status_code == 403 and "mocap token" in response.json()["detail"]


def test_the_robot_is_told_which_behaviour_to_perform_window_by_window(proxemics):
    s = proxemics
    seen = []
    for k in range(6):
        command = s.command()
        interaction = command["interaction"]
        assert interaction["active_parameters"][0] == interaction["distance_parameter"]
        assert command["script"] == interaction["lines"]
        seen.append(interaction["key"])
        s.clock(10.0 * (k + 1))
    assert all(a != b for a, b in itertools.pairwise(seen))  # never twice in a row


def test_frames_of_a_closed_behaviour_are_refused_as_late(proxemics):
    s = proxemics
    stream(s, 0.0, 11.0)  # a frame past 10 s closes the first behaviour at once
    assert len(s.timeline()["windows"]) == 1
    late = post(s, "late", frames(9.9, 10.0)[:1])
    assert late["rejected"][0]["reason"].startswith("late: its behaviour closed")


def live_proxemics(client, alice, make_patient):
    created = client.post(
        "/api/sessions",
        headers=alice,
        json={"patient_id": make_patient(), "protocol": "mitsunaga-proxemics",
              "learner": "pgrl", "clock": "live", "settings": {"seed": 3}},
    )  # fmt: skip
    assert created.status_code == 201, created.text
    session = created.json()
    started = client.post(f"/api/sessions/{session['id']}/start", headers=alice)
    assert started.status_code == 200, started.text
    return session, datetime.fromisoformat(started.json()["clock_time"])


def test_the_servers_clock_waits_for_late_frames_before_closing_a_behaviour(
    app, client, alice, make_patient
):
    from app.adaptation.pose import LATE_SECONDS
    from app.sessions.service import tick_live_sessions

    session, began = live_proxemics(client, alice, make_patient)
    url = f"/api/sessions/{session['id']}"
    headers = bearer(session["mocap_token"])

    def live_frames(start: float, end: float) -> list[dict]:
        return [
            {"t": (began + timedelta(seconds=k / 60)).isoformat(), "human": STARE, "robot": ROBOT}
            for k in range(round(start * 60), round(end * 60))
        ]

    def send(batch_id: str, samples: list[dict]) -> dict:
        response = client.post(
            f"{url}/pose-samples", headers=headers, json={"batch_id": batch_id, "samples": samples}
        )
        assert response.status_code == 200, response.text
        return response.json()

    factory = app.state.sessionmaker
    assert send("early", live_frames(0.0, 8.0))["accepted"] == 480
    # The behaviour has ended, its last frames are still on their way: it stays open.
    assert tick_live_sessions(factory, now=began + timedelta(seconds=10 + LATE_SECONDS / 2)) == []
    on_time = send("on-time", live_frames(8.0, 10.0))
    assert on_time["accepted"] == 120 and on_time["rejected"] == []
    # Past the grace, the server's clock closes it with every frame counted.
    closing = began + timedelta(seconds=10 + LATE_SECONDS + 0.1)
    assert tick_live_sessions(factory, now=closing) == [session["id"]]
    windows = client.get(f"{url}/timeline", headers=alice).json()["windows"]
    # 5 Hz steps are counted from the epoch: a start inside a step gives 51 of them.
    assert [(w["pose_points"] in (50, 51), w["reward"]) for w in windows] == [(True, 500.0)]
    too_late = send("too-late", live_frames(9.8, 10.0))
    assert too_late["accepted"] == 0 and too_late["rejected"][0]["reason"].startswith("late")
    assert client.get(f"{url}/verify", headers=alice).json()["consistent"] is True

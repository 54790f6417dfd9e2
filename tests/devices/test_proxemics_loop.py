"""A simulated participant seen by motion capture plays a session through the mocap bridge."""

from __future__ import annotations

import re
from typing import Any

from device_helpers import PASSWORD, LosingAnswers, demo_settings

from app.cli import main
from app.demo import run_demo
from app.simulation.proxemics_participant import builtin_cohort


def proxemics_session(clinic, **settings: Any) -> dict[str, Any]:
    """A simulated-clock mitsunaga-proxemics session, not started."""
    return clinic.new_proxemics_session(clock="simulated", seed=5, **settings)


def test_attune_simulate_session_plays_a_participant_through_the_mocap_bridge(
    clinic_factory, capsys, monkeypatch
):
    monkeypatch.setenv("ATTUNE_PASSWORD", PASSWORD)
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, session_minutes=0.5)
        argv = ["simulate", "session", "--server", clinic.url, "--session", str(session["id"]),
                "--username", "therapist", "--speed", "0", "--patient-seed", "2",
                "--protocol", "mitsunaga-proxemics", f"--mocap-token={session['mocap_token']}",
                f"--robot-token={session['robot_token']}"]  # fmt: skip
        assert main(argv) == 0
        out = capsys.readouterr().out
        timeline = clinic.client.get(f"/api/sessions/{session['id']}/timeline").json()
        # Again on the finished session: refused, with a message.
        assert main(argv) == 1
        assert "is finished already" in capsys.readouterr().err
    participant = builtin_cohort()[1][2]
    assert f"simulated participant {participant.code}" in out
    assert "behaviour   3" in out and "behaviour   4" not in out
    assert "finished: 1800 frames sent, 1800 taken by the server, 0 refused" in out
    assert "the log replays consistently" in out
    # Every behaviour scored from the 60 Hz frames, 50 points at 5 Hz each.
    assert [(w["told"], w["pose_points"]) for w in timeline["windows"]] == [(True, 50)] * 3
    assert set(timeline["learned"]) == {p["name"] for p in timeline["parameters"]}
    learned = timeline["learned"]["intimate_distance"]
    preferred = participant.preferred["intimate_distance"]
    assert re.search(rf"Intimate distance \(m\) +{learned:.2f} +preferred +{preferred:.2f}", out)


def test_attune_simulate_session_reads_the_timeline_again_when_its_answer_comes_late(
    clinic_factory, capsys, monkeypatch
):
    # Under load the session's timeline (every behaviour scored from its frames) can be
    # answered after the client's 10 s: the session has played, and its report must print.
    import app.devices.closed_loop as closed_loop

    transport = LosingAnswers(("GET", "/timeline"))
    signed_in = closed_loop.sign_in

    def sign_in_late(*args: Any, **kwargs: Any):
        client = signed_in(*args, **kwargs)
        client._transport = transport
        return client

    monkeypatch.setattr(closed_loop, "sign_in", sign_in_late)
    monkeypatch.setenv("ATTUNE_PASSWORD", PASSWORD)
    with clinic_factory() as clinic:
        session = proxemics_session(clinic, session_minutes=0.5)
        argv = ["simulate", "session", "--server", clinic.url, "--session", str(session["id"]),
                "--username", "therapist", "--speed", "0",
                f"--mocap-token={session['mocap_token']}"]  # fmt: skip
        assert main(argv) == 0
    assert transport.lost == [("GET", "/timeline")]
    out = capsys.readouterr().out
    assert "Intimate distance (m)" in out and "finished: 1800 frames sent" in out


def test_attune_simulate_session_refuses_a_motion_capture_session_without_its_token(
    clinic_factory, capsys, monkeypatch
):
    monkeypatch.setenv("ATTUNE_PASSWORD", PASSWORD)
    monkeypatch.delenv("ATTUNE_MOCAP_TOKEN", raising=False)
    with clinic_factory() as clinic:
        session = proxemics_session(clinic)
        base = ["simulate", "session", "--server", clinic.url, "--session", str(session["id"]),
                "--username", "therapist"]  # fmt: skip
        cases = [
            ([*base, "--token", session["scale_token"]], "give its mocap token"),
            ([*base, "--mocap-token", "x", "--protocol", "tapus-exp1"], "not tapus-exp1"),
            ([*base, "--mocap-token", "x", "--cohort", "tapus2008"], "--cohort-file"),
        ]
        for argv, expected in cases:
            assert main(argv) == 2
            assert expected in capsys.readouterr().err, argv
        assert main([*base, "--mocap-token", "not-the-token", "--speed", "0"]) == 1
        assert "refused" in capsys.readouterr().err


def test_attune_demo_runs_the_mitsunaga_protocol_with_its_participant(tmp_path):
    settings = demo_settings(tmp_path)
    said: list[str] = []
    code = run_demo(
        settings=settings,
        host="127.0.0.1",
        port=0,
        speed=0,
        seed=4,
        learner="pgrl",
        keep_serving=False,
        protocol="mitsunaga-proxemics",
        session_minutes=0.5,
        say=said.append,
    )
    assert code == 0, said
    text = "\n".join(said)
    assert "poses go through the motion-capture bridge" in text
    assert re.search(r"Session \d+ finished: 3 behaviours in 0 min, 3 scored", text), text
    assert "Frames sent: 1800; taken by the server: 1800" in text
    assert "Learned (mean of the last quarter)" in text

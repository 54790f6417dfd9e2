"""The closed loop end to end: patient → scale → pty → bridge → API → engine → robot → patient."""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
from datetime import UTC, datetime, timedelta
from typing import Any

import httpx
import numpy as np
import pytest
from device_helpers import PASSWORD, LosingAnswers, Running, wait_for

from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.cli import main
from app.devices.closed_loop import ClosedLoop, LoopSettings, SessionClock
from app.devices.closed_loop.scale_rig import RestingPoster
from app.devices.common.poster import Answered
from app.devices.robot.simulator import EXIT_OK, EXIT_REFUSED, RobotSimulator, describe
from app.simulation.cohorts import builtin_cohort
from app.simulation.patient import SimulatedPatient

SEED = 5


def simulated_patient(seed: int = SEED) -> SimulatedPatient:
    return builtin_cohort("tapus2008").sample(generator(np.random.SeedSequence([seed, 0])))


def simulated_session(clinic, patient: SimulatedPatient, **settings: Any) -> dict[str, Any]:
    """A simulated-clock session, not started, for a new patient with the patient's intake."""
    number = len(clinic.client.get("/api/patients").json()) + 1
    record = clinic.client.post("/api/patients", json={"code": f"SIM-{number:03d}"})
    record.raise_for_status()
    pid = record.json()["id"]
    scores = {"E": round(patient.extraversion), "N": 8, "L": 2}
    clinic.client.post(
        f"/api/patients/{pid}/intake", json={"instrument": "epi", "scores": scores}
    ).raise_for_status()
    created = clinic.client.post(
        "/api/sessions",
        json={
            "patient_id": pid,
            "protocol": "tapus-exp1",
            "learner": "thompson",
            "clock": "simulated",
            "settings": {"seed": SEED, **settings},
        },
    )
    created.raise_for_status()
    return created.json()


def play(clinic, session, patient, *, speed: float, seed: int = SEED, **loop: Any):
    closed = ClosedLoop(
        client=clinic.client,
        session_id=session["id"],
        scale_token=session["scale_token"],
        robot_token=session["robot_token"],
        patient=patient,
        rng=generator(np.random.SeedSequence([seed, 1])),
        settings=LoopSettings(speed=speed, noise_seed=seed),
        **loop,
    )
    return closed.run()


def log_of(clinic, session_id: int) -> list[dict[str, Any]]:
    response = clinic.client.get(f"/api/sessions/{session_id}/events", params={"limit": 5000})
    response.raise_for_status()
    return response.json()


def robot_in_thread(clinic, session, poll: float = 0.005) -> tuple[RobotSimulator, Running]:
    robot = RobotSimulator(clinic.url, session["id"], session["robot_token"], poll_seconds=poll)
    return robot, Running(robot.run)


# --- the shared clock ----------------------------------------------------------------------


class Wall:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


def test_the_clock_runs_at_k_times_the_wall_and_waits_just_before_the_windows_end():
    wall = Wall()
    origin = datetime(2024, 5, 1, 9, 0, tzinfo=UTC)
    clock = SessionClock(origin, 0.0, 60.0, monotonic=wall, sleep=wall.sleep)
    clock.run(0.0, 29.999)
    wall.now += 0.25
    assert clock.seconds() == pytest.approx(15.0)
    assert clock.now() == origin + timedelta(seconds=15)
    wall.now += 10  # far past the window's end: the clock waits there
    assert clock.seconds() == pytest.approx(29.999)
    assert clock.advance(40.0) is True and clock.seconds() == pytest.approx(29.999)
    clock.run(30.0, 59.999)  # the patient moved the session's clock: the next window
    assert clock.seconds() == pytest.approx(30.0)
    assert clock.advance(45.0) is True
    assert clock.seconds() == pytest.approx(45.0, abs=0.02)
    assert wall.now - 110.25 == pytest.approx(0.25, abs=0.001)  # 15 s at 60x
    clock.hold()
    wall.now += 5
    assert clock.seconds() == pytest.approx(45.0, abs=0.02)  # paused: no session time
    clock.release()
    assert clock.advance(46.0, budget=0.001) is False  # 1 s takes 1/60 s of wall time


def test_a_stepped_clock_moves_only_when_the_patient_moves_it():
    clock = SessionClock(datetime(2024, 5, 1, tzinfo=UTC), 0.0, 0.0)
    clock.run(0.0, 29.999)
    assert clock.seconds() == 0.0
    assert clock.advance(12.5) is True and clock.seconds() == 12.5
    assert clock.advance(3.0) is True and clock.seconds() == 12.5  # never backwards
    assert clock.advance(31.0) is True and clock.seconds() == 29.999


def test_exercise_times_are_the_counts_of_the_model_in_order_within_the_window():
    patient = simulated_patient()
    space = get_protocol("tapus-exp1").space(patient.personality)
    behaviour = patient.preference(space)
    times = patient.exercise_times(space, behaviour, 30.0, 60.0, -math.inf, generator(3))
    count = patient.exercises(space, behaviour, 30.0, 60.0, -math.inf, generator(3))
    assert len(times) == count > 0
    assert times == sorted(times) and all(30.0 <= t < 60.0 for t in times)
    # Distracted by a change at 30 s, the patient does fewer exercises in its first 8 s.
    rng = generator(4)
    early = late = 0
    for _ in range(300):
        for t in patient.exercise_times(space, behaviour, 30.0, 46.0, 30.0, rng):
            early, late = (early + 1, late) if t < 38.0 else (early, late + 1)
    assert early < 0.85 * late


# --- the whole path ------------------------------------------------------------------------


def test_a_whole_session_runs_through_scale_bridge_and_robot(clinic_factory):
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient)
        sid = session["id"]
        robot, running = robot_in_thread(clinic, session, poll=0.02)
        result = play(clinic, session, patient, speed=0)
        assert running.exit_code() == EXIT_OK  # the robot stopped by itself at the end

        server = clinic.client.get(f"/api/sessions/{sid}").json()
        assert server["status"] == result.status == "finished"
        assert len(server["windows"]) == len(result.windows) == 30
        assert result.pencils > 60
        assert server["exercise_total"] == result.pencils == clinic.total(sid)
        verdict = clinic.client.get(f"/api/sessions/{sid}/verify").json()
        assert verdict["consistent"] is True and result.consistent is True

        # Every pencil counted in the window the patient dropped it in.
        closed = [e["data"] for e in log_of(clinic, sid) if e["type"] == "window_closed"]
        assert [w["exercises"] for w in closed] == [w.pencils for w in result.windows]
        counted = [e for e in log_of(clinic, sid) if e["type"] == "exercise_counted"]
        start = datetime.fromisoformat(server["started_at"])
        for event in counted:
            seconds = (datetime.fromisoformat(event["data"]["occurred_at"]) - start).total_seconds()
            assert event["data"]["window"] == int(seconds // 30)
        # The scale saw pencils settle one by one or in small groups, never over the limit.
        sizes = [e["data"]["count"] for e in counted]
        assert sum(sizes) == result.pencils
        assert max(sizes) <= 10 and sizes.count(1) > len(sizes) / 3
        assert all(e["data"]["weight_grams"] > 0 for e in counted)

        # The patient saw every behaviour the engine chose; the robot acted on each it saw.
        changes = [
            e["data"]["version"] for e in log_of(clinic, sid) if e["type"] == "behaviour_changed"
        ]
        assert result.versions == changes and len(changes) > 3
        seen = [p.version for p in robot.performed if p.status == "running"]
        assert seen == sorted(set(seen)) and set(seen) <= set(changes)
        assert seen[-1] == changes[-1] == server["behaviour_version"]
        assert robot.ended in ("finished", "token expired")


def test_a_session_plays_to_its_end_though_the_server_answers_late(clinic_factory):
    """Under load an answer can come after the client's timeout: the server started the
    session or moved its clock all the same, and the loop must not stop there."""
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient)
        sid = session["id"]
        transport = LosingAnswers(("POST", "/start"), ("POST", "/clock"), ("GET", f"/{sid}"))
        with httpx.Client(
            base_url=clinic.url, headers=clinic.client.headers, transport=transport, timeout=10
        ) as late:
            result = play(dataclasses.replace(clinic, client=late), session, patient, speed=0)
        assert len(transport.lost) == 3
        server = clinic.client.get(f"/api/sessions/{sid}").json()
        assert server["status"] == result.status == "finished"
        assert len(server["windows"]) == len(result.windows) == 30
        assert server["exercise_total"] == result.pencils == clinic.total(sid)
        assert result.consistent is True


def test_the_speed_changes_the_wall_time_only(clinic_factory):
    """At 60x a 3-minute session takes 3 s and gives the same counts as stepping the clock."""
    patient = simulated_patient(8)
    with clinic_factory() as clinic:
        stepped = play(
            clinic, simulated_session(clinic, patient, session_minutes=3), patient, speed=0, seed=8
        )
        session = simulated_session(clinic, patient, session_minutes=3)
        timed = play(clinic, session, patient, speed=60, seed=8)
        assert timed.status == stepped.status == "finished"
        assert [w.pencils for w in timed.windows] == [w.pencils for w in stepped.windows]
        assert timed.versions == stepped.versions
        assert len(timed.windows) == 6 and timed.ok and timed.consistent
        # Paced at 60x, 3 minutes cannot pass in under 3 s (an upper bound would time the
        # machine's load, not Attune).
        assert timed.wall_seconds >= 3.0
        assert clinic.total(session["id"]) == timed.pencils


def test_the_patient_reacts_to_a_clinicians_override_within_the_window(clinic_factory):
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient, session_minutes=2)
        sid = session["id"]
        chosen: dict[str, int] = {}

        def override() -> None:
            command = clinic.client.get(f"/api/sessions/{sid}/robot-command").json()
            chosen["level"] = 1 if command["parameters"][1]["level"] != 1 else 2
            clinic.client.post(
                f"/api/sessions/{sid}/override", json={"parameters": {"distance": chosen["level"]}}
            ).raise_for_status()

        def on_window(record) -> None:
            if record.index == 0:  # a clinician changes the distance during the second window
                threading.Timer(0.1, override).start()

        # 20x: a 30 s window is 1.5 s of wall time, room for the override's request on a busy
        # machine (at 60x a slow answer landed in the next window).
        result = play(clinic, session, patient, speed=20, on_window=on_window)
        assert result.ok and result.consistent and result.status == "finished"
        changes = [e["data"] for e in log_of(clinic, sid) if e["type"] == "behaviour_changed"]
        by_hand = [c["version"] for c in changes if c["reason"] == "override"]
        assert len(by_hand) == 1
        # The patient saw it within the window, and drew the rest of the window's pencils under it.
        second = result.windows[1]
        assert second.version == by_hand[0]
        assert second.behaviour[1]["level"] == chosen["level"]
        assert result.versions == [c["version"] for c in changes]


def test_a_full_bin_is_emptied_and_nothing_is_lost(clinic_factory, caplog):
    caplog.set_level(logging.INFO, logger="attune.simulate")
    # Pencils of 400 g: the 6.2 kg balance takes 13 of them.
    patient = dataclasses.replace(simulated_patient(), pencil_grams=400.0)
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient, session_minutes=2)
        result = play(clinic, session, patient, speed=0)
        assert result.pencils > 26
        assert result.ok and result.consistent and result.status == "finished"
    assert caplog.text.count("the bin is full") >= 2


def test_the_patient_stops_when_the_clinician_stops_the_session(clinic_factory):
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient)
        sid = session["id"]

        def stop_after_the_third(record) -> None:
            if record.index == 2:
                at = clinic.client.get(f"/api/sessions/{sid}").json()["clock_time"]
                clinic.client.post(f"/api/sessions/{sid}/stop", json={"at": at}).raise_for_status()

        result = play(clinic, session, patient, speed=0, on_window=stop_after_the_third)
        assert result.status == "finished" and len(result.windows) == 3
        assert result.ok and result.consistent
        assert clinic.total(sid) == result.pencils == sum(w.pencils for w in result.windows)


def test_the_patient_rests_while_the_clinician_pauses_and_no_pencil_is_refused(
    clinic_factory, caplog
):
    caplog.set_level(logging.INFO, logger="attune.simulate")
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient, session_minutes=2)
        sid = session["id"]
        loops: list[Any] = []
        seen: dict[str, Any] = {}

        def pause_rest_resume() -> None:
            # From the dashboard: no 'at', the pause is at the session's clock.
            seen["pause"] = clinic.client.post(f"/api/sessions/{sid}/pause").status_code
            wait_for(lambda: "the patient rests" in caplog.text, what="the patient resting")
            seen["resting"] = loops[0].pencils
            threading.Event().wait(0.3)  # 18 s of session time at 60x, were it running
            seen["rested"] = loops[0].pencils
            seen["resume"] = clinic.client.post(f"/api/sessions/{sid}/resume").status_code

        def on_window(record) -> None:
            if record.index == 0:
                threading.Timer(0.1, pause_rest_resume).start()

        result = play(
            clinic, session, patient, speed=60, on_window=on_window, on_ready=loops.append
        )
        assert seen["pause"] == seen["resume"] == 200
        assert seen["resting"] == seen["rested"]
        assert result.ok and result.consistent and result.status == "finished"
        assert len(result.windows) == 4
        log = log_of(clinic, sid)
        types = [e["type"] for e in log]
        assert "exercise_held" not in types and "held_events" not in types
        paused, resumed = types.index("paused"), types.index("resumed")
        assert "exercise_counted" not in types[paused:resumed]
        assert clinic.total(sid) == result.pencils
    assert "but the server counts" not in caplog.text


def test_a_pencil_whose_post_a_pause_overtook_is_counted_once_the_session_runs(clinic_factory):
    # The race of the test above, made certain: the poster looks (running), the clinician
    # pauses, then the pencil's post arrives and the server refuses it as paused.
    with clinic_factory() as clinic:
        session = simulated_session(clinic, simulated_patient(), session_minutes=2)
        sid = session["id"]
        start = datetime(2024, 5, 1, 9, 0, tzinfo=UTC)
        clinic.client.post(f"/api/sessions/{sid}/start", json={"at": start.isoformat()})
        looks = 0

        def status() -> str:
            nonlocal looks
            looks += 1
            if looks == 1:  # from the dashboard: no 'at', the pause is at the session's clock
                clinic.client.post(f"/api/sessions/{sid}/pause").raise_for_status()
                return "running"  # what the poster saw just before
            if looks == 3:
                clinic.client.post(f"/api/sessions/{sid}/resume").raise_for_status()
            return clinic.client.get(f"/api/sessions/{sid}").json()["status"]

        poster = RestingPoster(
            clinic.url, sid, session["scale_token"], status=status, stop=threading.Event()
        )
        # Dropped 5 s into the session: after the session's clock, where the pause is.
        pencil = {"id": "scale-1", "occurred_at": (start + timedelta(seconds=5)).isoformat()}
        assert poster.post([{**pencil, "count": 1, "weight_grams": 7.5}]) == Answered(
            [("scale-1", "accepted", None)], 1
        )
        types = [e["type"] for e in log_of(clinic, sid)]
        assert types.index("resumed") < types.index("exercise_counted")
        assert clinic.total(sid) == 1


def test_the_patient_stops_when_the_clinician_aborts_mid_window(clinic_factory):
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient, session_minutes=2)
        sid = session["id"]

        def on_window(record) -> None:
            if record.index == 0:
                abort = lambda: clinic.client.post(f"/api/sessions/{sid}/abort")  # noqa: E731
                threading.Timer(0.1, abort).start()

        # 20x: a 30 s window is 1.5 s of wall time, room for the override's request on a busy
        # machine (at 60x a slow answer landed in the next window).
        result = play(clinic, session, patient, speed=20, on_window=on_window)
        assert result.status == "aborted" and len(result.windows) == 1
        assert result.exercise_total == clinic.total(sid) <= result.pencils


def test_an_existing_running_session_is_played_from_where_it_is(clinic_factory):
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient, session_minutes=2)
        sid = session["id"]
        start = datetime(2024, 5, 1, 9, 0, tzinfo=UTC)
        clinic.client.post(f"/api/sessions/{sid}/start", json={"at": start.isoformat()})
        # The scale counted two exercises before; the clock is at 45 s.
        scale = {"Authorization": f"Bearer {session['scale_token']}"}
        events = [
            {"id": f"before-{i}", "occurred_at": (start + timedelta(seconds=10 + i)).isoformat()}
            for i in range(2)
        ]
        clinic.client.post(
            f"/api/sessions/{sid}/exercise-events", json={"events": events}, headers=scale
        ).raise_for_status()
        clinic.client.post(
            f"/api/sessions/{sid}/clock", json={"now": (start + timedelta(seconds=45)).isoformat()}
        ).raise_for_status()
        result = play(clinic, session, patient, speed=0)
        assert result.base_total == 2 and result.ok and result.consistent
        assert [(w.start, w.end) for w in result.windows] == [
            (45.0, 60.0),
            (60.0, 90.0),
            (90.0, 120.0),
        ]
        assert clinic.total(sid) == 2 + result.pencils


# --- the simulated robot -------------------------------------------------------------------


def test_the_robot_follows_version_changes_holds_still_when_paused_and_stops_at_the_end(
    clinic_factory, caplog
):
    caplog.set_level(logging.INFO, logger="attune.robot")
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient)
        sid = session["id"]
        start = datetime(2024, 5, 1, 9, 0, tzinfo=UTC)
        robot, running = robot_in_thread(clinic, session, poll=0.01)
        wait_for(lambda: robot.status == "created", what="the robot to read the command")
        clinic.client.post(f"/api/sessions/{sid}/start", json={"at": start.isoformat()})
        wait_for(lambda: robot.version == 1, what="the starting behaviour")
        clinic.client.post(
            f"/api/sessions/{sid}/override", json={"parameters": {"distance": 3, "speed": 2}}
        ).raise_for_status()
        wait_for(lambda: robot.version == 2, what="the overridden behaviour")
        command = clinic.client.get(f"/api/sessions/{sid}/robot-command").json()
        distance = command["parameters"][1]["value"]
        speed = command["parameters"][2]["value"]
        assert robot.performed[-1].text.startswith(f"moving to {distance:g} m at {speed:g} m/s")
        assert f"saying: {command['script'][0]!r}" in describe(command)
        assert f"moving to {distance:g} m at {speed:g} m/s" in caplog.text

        clinic.client.post(f"/api/sessions/{sid}/pause").raise_for_status()
        wait_for(lambda: robot.status == "paused", what="the pause")
        assert "the session is paused: holding still" in caplog.text
        clinic.client.post(f"/api/sessions/{sid}/resume").raise_for_status()
        wait_for(lambda: robot.status == "running", what="the resume")
        assert running.alive
        clinic.client.post(
            f"/api/sessions/{sid}/stop", json={"at": (start + timedelta(minutes=2)).isoformat()}
        ).raise_for_status()
        assert running.exit_code() == EXIT_OK
        assert robot.ended == "token expired" and "the session has ended; stopping" in caplog.text
        assert [p.version for p in robot.performed] == [0, 1, 2]


def test_the_robot_holds_its_behaviour_through_a_server_outage(clinic_factory, caplog):
    caplog.set_level(logging.INFO, logger="attune.robot")
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient)
        clinic.client.post(
            f"/api/sessions/{session['id']}/start", json={"at": datetime.now(UTC).isoformat()}
        ).raise_for_status()
    # The server is down now.
    robot = RobotSimulator(
        clinic_factory.url, session["id"], session["robot_token"], poll_seconds=0.01
    )
    robot.max_retry_seconds = 0.05
    running = Running(robot.run)
    wait_for(lambda: robot.reachable is False, what="the outage")
    assert "cannot reach the server" in caplog.text and "holding still" in caplog.text
    assert running.alive
    with clinic_factory():
        wait_for(lambda: robot.version == 1, what="the robot to read the command again")
        assert "the server is reachable again" not in caplog.text or robot.reachable
        assert running.finish() == EXIT_OK


def test_the_robot_with_a_wrong_token_stops_with_exit_3(clinic_factory, caplog):
    patient = simulated_patient()
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient)
        robot = RobotSimulator(clinic.url, session["id"], session["scale_token"], poll_seconds=0.01)
        assert robot.run() == EXIT_REFUSED
        assert "not the session's robot token" in caplog.text


# --- the command line ----------------------------------------------------------------------


def test_attune_simulate_session_prints_the_bin_and_the_servers_count(
    clinic_factory, capsys, monkeypatch
):
    patient = simulated_patient()
    monkeypatch.setenv("ATTUNE_PASSWORD", PASSWORD)
    with clinic_factory() as clinic:
        session = simulated_session(clinic, patient, session_minutes=2)
        argv = ["simulate", "session", "--server", clinic.url, "--session", str(session["id"])]
        argv += ["--username", "therapist", "--speed", "0", "--patient-seed", "3"]
        argv += [f"--token={session['scale_token']}", f"--robot-token={session['robot_token']}"]
        assert main(argv) == 0
        out = capsys.readouterr().out
        total = clinic.total(session["id"])
        # Run again on the finished session: refused, with a message.
        assert main(argv) == 2
        assert "is finished" in capsys.readouterr().err
    assert "simulated Scout Pro on /dev/pts/" in out
    assert "window  4" in out and "window  5" not in out
    assert (
        f"finished: {total} pencils in the bin, the server's exercise_total {total}: equal" in out
    )
    assert "the log replays consistently" in out


def test_attune_simulate_session_refuses_what_cannot_work(clinic_factory, capsys, monkeypatch):
    monkeypatch.setenv("ATTUNE_PASSWORD", PASSWORD)
    with clinic_factory() as clinic:
        live = clinic.new_session()
        base = ["simulate", "session", "--server", clinic.url, "--session", str(live["id"])]
        cases = [
            ([*base, "--username", "therapist"], "scale token"),
            ([*base, "--token", "x"], "username"),
            ([*base, "--token", "x", "--username", "therapist"], "live clock"),
        ]
        for argv, expected in cases:
            assert main(argv) == 2
            err = capsys.readouterr().err
            assert err.startswith("attune: error: ") and expected in err, err
        monkeypatch.setenv("ATTUNE_PASSWORD", "wrong")
        assert main([*base, "--token", "x", "--username", "therapist"]) == 2
        assert "cannot sign in" in capsys.readouterr().err
        patient = simulated_patient()
        session = simulated_session(clinic, patient)
        monkeypatch.setenv("ATTUNE_PASSWORD", PASSWORD)
        argv = ["simulate", "session", "--server", clinic.url, "--session", str(session["id"])]
        assert main([*argv, "--username", "therapist", "--token", "not-the-token"]) == 1
        assert "scale token is refused" in capsys.readouterr().err
        assert clinic.client.get(f"/api/sessions/{session['id']}").json()["status"] == "created"


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--speed", "-1"], "--speed"),
        (["--max-pencils", "60"], "more than 50"),
        (["--session", "0"], "at least 1"),
        (["--server", "ftp://x"], "http"),
    ],
)
def test_attune_simulate_session_bad_arguments_exit_2(capsys, extra, expected):
    argv = ["simulate", "session", "--server", "http://127.0.0.1:9", "--session", "1", *extra]
    with pytest.raises(SystemExit) as caught:
        main(argv)
    assert caught.value.code == 2
    assert expected in capsys.readouterr().err


def test_attune_robot_simulate_needs_a_token_and_refuses_a_wrong_one(
    clinic_factory, capsys, monkeypatch
):
    monkeypatch.delenv("ATTUNE_ROBOT_TOKEN", raising=False)
    with pytest.raises(SystemExit) as caught:
        main(["robot", "simulate", "--server", "http://127.0.0.1:9", "--session", "x"])
    assert caught.value.code == 2
    assert main(["robot", "simulate", "--server", "http://127.0.0.1:9", "--session", "1"]) == 2
    assert "robot token" in capsys.readouterr().err
    with clinic_factory() as clinic:
        session = clinic.new_session()
        argv = ["robot", "simulate", "--server", clinic.url, "--session", str(session["id"])]
        assert main([*argv, "--token", "wrong", "--poll", "0.01"]) == EXIT_REFUSED

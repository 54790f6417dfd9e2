"""Whole sessions driven through the API on a simulated clock, as the scale and robot would."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.adaptation.engine import Engine
from app.adaptation.gate import Gate
from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.adaptation.scripts import INTROVERT_STYLES
from app.simulation.cohorts import builtin_cohort

SEED = 11


def spread(s, key: str, start: float, end: float, count: int) -> list[dict]:
    """``count`` exercise events spread evenly over session seconds [start, end)."""
    step = (end - start) / max(count, 1)
    return [s.event(f"{key}-{i}", round(start + step * (i + 0.5), 3)) for i in range(count)]


def run_window(s, key: str, start: float, end: float, count: int) -> dict:
    """The robot reads its command, the scale posts ``count`` exercises, the clock moves on.

    ``start`` and ``end`` are clock seconds from START; returns the robot's command.
    """
    command = s.command()
    if count:
        s.exercises(*spread(s, key, start, end, count))
    assert s.command() == command, "the behaviour changed inside a window"
    s.clock(end)
    return command


def per_level_of_windows(windows: list[dict]) -> dict[str, dict[str, float]]:
    totals: dict[str, dict[str, float]] = {}
    for w in windows:
        for name, level in w["behaviour"].items():
            by_level = totals.setdefault(name, {})
            by_level[str(level)] = by_level.get(str(level), 0.0) + w["end"] - w["start"]
    return totals


def nonzero(seconds: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    return {name: {k: v for k, v in by.items() if v} for name, by in seconds.items()}


def normal(data):
    return json.loads(json.dumps(data))


def assert_consistent(s) -> None:
    response = s.client.get(s.url("/verify"), headers=s.clinician)
    assert response.status_code == 200
    verdict = response.json()
    assert verdict == {"entries": len(s.events()), "consistent": True, "mismatches": []}


def types_after(log: list[dict], seq: int) -> list[str]:
    return [e["type"] for e in log if e["seq"] > seq]


def test_a_whole_simulated_session_adapts_as_the_learner_decides(make_patient, make_session):
    patient = builtin_cohort("tapus2008").sample(generator(np.random.SeedSequence([SEED, 0])))
    s = make_session(
        make_patient("P-SIM", personality=patient.personality),
        learner="pgrl",
        clock="simulated",
        settings={"seed": SEED},
    )
    space = get_protocol("tapus-exp1").space(patient.personality)
    rng = generator(SEED + 1)
    s.control("start", at=s.at(0))
    commands, counts = [], []
    version, changed_at = None, -1e9
    for index in range(30):
        start, end = index * 30.0, index * 30.0 + 30.0
        command = s.command()
        behaviour = tuple(p["level"] for p in command["parameters"])
        if version is not None and command["version"] != version:
            changed_at = start
        version = command["version"]
        count = patient.exercises(space, behaviour, start, end, changed_at, rng)
        assert run_window(s, f"x{index}", start, end, count) == command
        commands.append(s.levels(command["parameters"]))
        counts.append(count)

    session = s.read()
    assert session["status"] == "finished"
    assert session["active_seconds"] == 900
    log = s.events()
    assert log[-1]["type"] == "finished"
    assert log[-1]["data"]["reason"] == "session length reached"
    assert session["exercise_total"] == sum(counts) > 0
    assert len([e for e in log if e["type"] == "exercise_counted"]) == sum(counts)
    windows = session["windows"]
    assert [w["index"] for w in windows] == list(range(30))
    assert [(w["start"], w["end"]) for w in windows] == [
        (30.0 * i, 30.0 * i + 30) for i in range(30)
    ]
    assert [w["exercises"] for w in windows] == counts
    assert [w["behaviour"] for w in windows] == commands
    assert len({tuple(c.values()) for c in commands}) > 1, "pgrl tried no other behaviour"

    # The same seed and the same exercises through a fresh engine give the same session.
    engine = Engine.create(
        space, "pgrl", generator(SEED), window_seconds=30, gate=Gate(mode="auto", fraction=0.9)
    )
    iterations = []
    for w, count in zip(windows, counts, strict=True):
        assert space.as_dict(engine.behaviour) == w["behaviour"], w["index"]
        assert engine.trial == w["trial"], w["index"]
        outcome = engine.close_window(exercises=count, start=w["start"], end=w["end"])
        assert (outcome.reward, outcome.told, outcome.adapting) == (
            w["reward"],
            w["told"],
            w["adapting"],
        )
        if outcome.iteration is not None:
            iterations.append({"learner": "pgrl", "window": outcome.index, **outcome.iteration})
    logged = [e["data"] for e in log if e["type"] == "learner_iteration"]
    assert len(logged) >= 5
    assert logged == normal(iterations)

    timeline = s.timeline()
    assert timeline["elapsed"] == 900
    seconds = timeline["seconds_at_level"]
    assert set(seconds) == {"style", "distance", "speed"}
    for name, by_level in seconds.items():
        assert sum(by_level.values()) == 900, name
    assert nonzero(seconds) == per_level_of_windows(windows)
    assert_consistent(s)
    # Once finished, the robot's command shows what it did last.
    last = s.client.get(s.url("/robot-command"), headers=s.clinician).json()
    assert last["status"] == "finished"
    assert s.levels(last["parameters"]) == windows[-1]["behaviour"]


def test_pause_time_is_not_session_time(running):
    s = running
    for index in range(2):
        run_window(s, f"w{index}", index * 30, index * 30 + 30, 3)
    s.exercises(s.event("a", 65), s.event("b", 70))
    paused = s.control("pause", at=s.at(75))
    assert paused["active_seconds"] == 75
    assert s.exercises(s.event("c", 100))["results"][0]["status"] == "rejected"
    # Ten minutes of pause close no window and add no time at any level.
    during = s.clock(675)
    assert during["status"] == "paused"
    assert during["active_seconds"] == 75
    assert len(during["windows"]) == 2
    assert all(sum(v.values()) == 75 for v in s.timeline()["seconds_at_level"].values())
    resumed = s.control("resume", at=s.at(675))
    assert resumed["window"]["index"] == 2
    assert resumed["window"]["ends_at"].replace("Z", "+00:00") == s.at(690)
    run_window(s, "w2", 680, 690, 1)
    for index in range(3, 30):
        run_window(s, f"w{index}", 600 + index * 30, 630 + index * 30, 2)
    session = s.read()
    assert session["status"] == "finished"
    assert session["active_seconds"] == 900
    windows = session["windows"]
    assert [w["index"] for w in windows] == list(range(30))
    assert all(w["end"] - w["start"] == 30 for w in windows)
    assert windows[2]["exercises"] == 3
    timeline = s.timeline()
    assert timeline["elapsed"] == 900
    for name, by_level in timeline["seconds_at_level"].items():
        assert sum(by_level.values()) == 900, name
    assert nonzero(timeline["seconds_at_level"]) == per_level_of_windows(windows)
    marks = [(m["type"], m["data"].get("active_seconds")) for m in timeline["marks"]]
    assert ("paused", 75) in marks and ("resumed", 75) in marks
    assert_consistent(s)


def test_a_session_stopped_at_seven_and_a_half_minutes(make_patient, make_session):
    patient = make_patient()
    # On a window boundary: 15 whole windows.
    whole = make_session(patient, learner="pgrl", clock="simulated", settings={"seed": SEED})
    whole.control("start", at=whole.at(0))
    for index in range(15):
        run_window(whole, f"w{index}", index * 30, index * 30 + 30, 2)
    stopped = whole.control("stop", at=whole.at(450))
    assert stopped["status"] == "finished"
    assert [(w["start"], w["end"]) for w in stopped["windows"]][-1] == (420, 450)
    assert len(stopped["windows"]) == 15
    # Inside a window (40-second windows): the last one is cut short, too short to learn from.
    cut = make_session(
        patient,
        learner="pgrl",
        clock="simulated",
        settings={"seed": SEED, "window_seconds": 40, "gate": "off"},
    )
    cut.control("start", at=cut.at(0))
    for index in range(11):
        run_window(cut, f"w{index}", index * 40, index * 40 + 40, 3)
    cut.exercises(cut.event("late", 445))
    stopped = cut.control("stop", at=cut.at(450), reason="patient tired")
    assert stopped["status"] == "finished"
    last = stopped["windows"][-1]
    assert (last["index"], last["start"], last["end"], last["exercises"]) == (11, 440, 450, 1)
    assert last["told"] is False
    assert stopped["learner_summary"]["windows"] == 11
    for s in (whole, cut):
        log = s.events()
        assert log[-1]["type"] == "stopped"
        assert log[-1]["data"]["active_seconds"] == 450
        assert "finished" not in [e["type"] for e in log]
        timeline = s.timeline()
        assert timeline["elapsed"] == 450
        for name, by_level in timeline["seconds_at_level"].items():
            assert sum(by_level.values()) == 450, name
        assert nonzero(timeline["seconds_at_level"]) == per_level_of_windows(s.read()["windows"])
        assert_consistent(s)


def test_a_clinician_override_changes_the_robot_at_once_and_the_learner_waits(
    make_patient, make_session
):
    s = make_session(
        make_patient(), learner="pgrl", clock="simulated", settings={"seed": SEED, "gate": "off"}
    )
    s.control("start", at=s.at(0))
    for index in range(2):
        run_window(s, f"w{index}", index * 30, index * 30 + 30, 3)
    s.clock(70)
    before = s.command()
    assert before["trial"] is True
    seq = s.read()["last_seq"]
    told = s.read()["learner_summary"]["windows"]
    overridden = s.control("override", parameters={"style": 4})
    assert overridden["control"] == "override"
    assert overridden["trial"] is False
    command = s.command()
    assert command["version"] == before["version"] + 1
    assert s.levels(command["parameters"]) == {**s.levels(before["parameters"]), "style": 4}
    assert command["parameters"][0]["label"] == "Nurturing"
    assert command["script"] == list(INTROVERT_STYLES["Nurturing"])
    assert command["trial"] is False
    log = s.events(after=seq)
    assert [e["type"] for e in log] == ["clinician_override", "behaviour_changed"]
    assert log[0]["data"] == {"parameters": {"style": 4}}
    assert log[1]["data"]["behaviour"] == s.levels(command["parameters"])
    assert log[1]["data"]["version"] == command["version"]
    assert (log[1]["data"]["reason"], log[1]["data"]["trial"]) == ("override", False)

    run_window(s, "w2", 70, 90, 4)
    for index in range(3, 5):
        run_window(s, f"w{index}", index * 30, index * 30 + 30, 6)
    s.clock(165)
    cleared = s.client.delete(s.url("/override"), headers=s.clinician)
    assert cleared.status_code == 200
    assert cleared.json()["control"] == "learner"
    # The window running when control came back finishes as it started; then the learner's
    # interrupted trial runs again.
    s.clock(180)
    back = s.command()
    assert back["trial"] is True
    assert back["parameters"] == before["parameters"]
    run_window(s, "w6", 180, 210, 3)

    windows = s.read()["windows"]
    assert [w["trial"] for w in windows] == [True, True, False, False, False, False, True]
    assert all(w["behaviour"]["style"] == 4 for w in windows[2:6])
    assert windows[6]["behaviour"] == s.levels(before["parameters"])
    logged = s.events(after=seq)
    assert "override_cleared" in [e["type"] for e in logged]
    # The learner was told nothing while the clinician decided.
    iterations = [e["data"]["window"] for e in logged if e["type"] == "learner_iteration"]
    assert all(w >= 6 for w in iterations)
    assert s.read()["learner_summary"]["windows"] == told + 1
    # 70 s to 180 s at the clinician's style, whatever the windows say.
    style = s.timeline()["seconds_at_level"]["style"]
    assert style["4"] == 110
    assert sum(style.values()) == 210
    assert_consistent(s)

    again = s.client.delete(s.url("/override"), headers=s.clinician)
    assert again.status_code == 409
    assert "no clinician override" in again.json()["detail"]
    for parameters, named in (({"volume": 2}, "volume"), ({"style": 9}, "style")):
        response = s.client.post(
            s.url("/override"), headers=s.clinician, json={"parameters": parameters}
        )
        assert response.status_code == 422
        assert named in response.json()["detail"]
    assert s.command() == s.client.get(s.url("/robot-command"), headers=s.robot).json()
    assert s.read()["control"] == "learner"


def test_freezing_learning_holds_the_behaviour_until_unfrozen(make_patient, make_session):
    s = make_session(
        make_patient(), learner="pgrl", clock="simulated", settings={"seed": SEED, "gate": "off"}
    )
    s.control("start", at=s.at(0))
    run_window(s, "w0", 0, 30, 3)
    s.clock(40)
    before = s.command()
    seq = s.read()["last_seq"]
    frozen = s.control("freeze")
    assert frozen["control"] == "frozen"
    assert frozen["trial"] is False
    held = s.command()
    assert (held["parameters"], held["version"]) == (before["parameters"], before["version"])
    assert held["trial"] is False
    assert [e["type"] for e in s.events(after=seq)] == ["learning_frozen"]
    assert "already" in s.control("freeze", expect=409)["detail"]
    run_window(s, "w1", 40, 60, 2)
    for index in range(2, 4):
        run_window(s, f"w{index}", index * 30, index * 30 + 30, 5)
    s.clock(130)
    assert s.control("unfreeze")["control"] == "learner"
    assert "not frozen" in s.control("unfreeze", expect=409)["detail"]
    s.clock(150)
    run_window(s, "w5", 150, 180, 3)
    windows = s.read()["windows"]
    assert [w["trial"] for w in windows] == [True, False, False, False, False, True]
    assert all(w["behaviour"] == s.levels(before["parameters"]) for w in windows[1:5])
    log = s.events(after=seq)
    held = [e["type"] for e in log if e["at"] < s.at(180).replace("+00:00", "Z")]
    assert "behaviour_changed" not in held
    assert held.count("learning_unfrozen") == 1
    iterations = [e["data"]["window"] for e in log if e["type"] == "learner_iteration"]
    assert all(w >= 5 for w in iterations)
    assert s.read()["learner_summary"]["windows"] == 2  # window 0 and window 5
    assert_consistent(s)


@pytest.mark.parametrize("action", ["override", "freeze"])
def test_the_learner_learns_nothing_from_windows_it_did_not_choose(
    make_patient, make_session, action
):
    # Engine.force: "run behaviour from now on without learning from it"; the machine's
    # override: "learning waits until it is cleared"; freeze: "freeze learning".
    s = make_session(
        make_patient(),
        learner="thompson",
        clock="simulated",
        settings={"seed": SEED, "gate": "off"},
    )
    s.control("start", at=s.at(0))
    for index in range(2):
        run_window(s, f"w{index}", index * 30, index * 30 + 30, 3)
    learner = s.read()["learner_summary"]
    if action == "override":
        s.control("override", parameters={"style": 4})
    else:
        s.control("freeze")
    for index in range(2, 5):
        run_window(s, f"w{index}", index * 30, index * 30 + 30, 12)
    assert s.read()["learner_summary"] == learner
    windows = s.read()["windows"]
    assert [w["trial"] for w in windows[2:]] == [False, False, False]
    # "told: whether the learner learnt from it"
    assert [w["told"] for w in windows[2:]] == [False, False, False]


def test_notes_and_the_survey_are_in_the_log(simulated):
    s = simulated
    s.control("start", at=s.at(0))
    s.control("notes", expect=201, text="patient arrived tired")
    s.clock(20)
    s.control("notes", expect=201, text="asked for a break")
    assert [e["at"] for e in s.events() if e["type"] == "note"] == [
        s.at(0).replace("+00:00", "Z"),
        s.at(20).replace("+00:00", "Z"),
    ]
    survey = {"preferred": {"style": 3, "distance": 1, "speed": 2}, "ratings": {"friendly": 6}}
    seq = s.read()["last_seq"]
    bad = [
        ({"preferred": {"style": 3, "distance": 1, "speed": 2, "volume": 1}}, "volume"),
        ({"preferred": {"style": 9, "distance": 1, "speed": 2}}, "style"),
        ({**survey, "ratings": {"friendly": 9}}, "friendly"),
        ({**survey, "ratings": {"friendly": 0}}, "friendly"),
        ({**survey, "ratings": {"funny": 5}}, "funny"),
        ({**survey, "mood": "good"}, "mood"),
    ]
    for body, named in bad:
        response = s.client.post(s.url("/survey"), headers=s.clinician, json=body)
        assert response.status_code == 422, (body, response.text)
        assert named in response.json()["detail"], (body, response.json())
    empty = s.client.post(s.url("/notes"), headers=s.clinician, json={"text": ""})
    assert empty.status_code == 422 and "text" in empty.json()["detail"]
    assert s.read()["last_seq"] == seq
    s.control("stop", at=s.at(30))
    s.control("survey", expect=201, **survey)
    log = s.events()
    notes = [e["data"] for e in log if e["type"] == "note"]
    assert notes == [{"text": "patient arrived tired"}, {"text": "asked for a break"}]
    surveys = [e["data"] for e in log if e["type"] == "survey"]
    assert surveys == [survey]
    assert log[-1]["type"] == "survey"
    marks = [m["data"] for m in s.timeline()["marks"] if m["type"] == "note"]
    assert marks == notes
    assert_consistent(s)


def test_a_note_can_be_added_before_a_simulated_session_starts(simulated):
    # The session machine records notes on a created session (machine.record); a live
    # session takes one, and a note's body has no 'at' a simulated session could give.
    s = simulated
    response = s.client.post(s.url("/notes"), headers=s.clinician, json={"text": "arrived"})
    assert response.status_code == 201, response.text
    assert [e["data"] for e in s.events() if e["type"] == "note"] == [{"text": "arrived"}]


def test_reading_a_finished_session_shows_the_learner_as_it_ended(make_patient, make_session):
    s = make_session(
        make_patient(),
        learner="pgrl",
        clock="simulated",
        settings={"seed": SEED, "gate": "off", "session_minutes": 1.5},
    )
    s.control("start", at=s.at(0))
    for index in range(3):
        run_window(s, f"w{index}", index * 30, index * 30 + 30, 2 + index)
    session = s.read()
    assert session["status"] == "finished"
    space = get_protocol("tapus-exp1").space("introvert")
    engine = Engine.create(space, "pgrl", generator(SEED), window_seconds=30, gate=Gate("off"))
    for index in range(3):
        engine.close_window(exercises=2 + index, start=index * 30, end=index * 30 + 30)
    # No window runs after the end: none is a trial, and the learner started no other.
    assert session["learner_summary"] == normal(engine.learner.summary())
    assert session["trial"] is False
    command = s.client.get(s.url("/robot-command"), headers=s.clinician).json()
    assert command["trial"] is False

"""The session machine: windows by session time, pauses, the end, overrides, exact replay."""

import contextlib
import json
from datetime import UTC, datetime, timedelta

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.adaptation.errors import AdaptationError
from app.sessions.entry_types import replay
from app.sessions.machine import Entry, SessionMachine, SessionStateError, machine_for

T0 = datetime(2026, 3, 2, 9, 0, tzinfo=UTC)
CREATED = {
    "protocol": "tapus-exp1",
    "personality": "extrovert",
    "learner": "pgrl",
    "learner_options": {},
    "seed": 5,
    "settings": {
        "window_seconds": 30.0,
        "session_minutes": 3.0,
        "gate": "off",
        "threshold": None,
        "gate_fraction": 0.9,
    },
}


def at(seconds: float) -> datetime:
    return T0 + timedelta(seconds=seconds)


def fresh(**settings):
    created = json.loads(json.dumps(CREATED))
    created["settings"].update(settings)
    return machine_for(created), created


def types(entries):
    return [e.type for e in entries]


def test_start_opens_the_first_window_with_the_learners_behaviour():
    m, _ = fresh()
    entries = m.start(at(0))
    assert types(entries) == ["started", "behaviour_changed"]
    assert entries[1].data["reason"] == "start" and entries[1].data["version"] == 1
    assert m.status == "running"


def test_exercises_fill_windows_and_an_empty_window_is_a_zero():
    m, _ = fresh()
    m.start(at(0))
    for t in (1, 5, 29):
        entries, counted = m.exercise(at(t), 1, None, at(t).isoformat())
        assert counted and types(entries) == ["exercise_counted"]
    # Nothing in the second window; an event in the third closes both.
    entries, _ = m.exercise(at(65), 2, None, at(65).isoformat())
    closed = [e.data for e in entries if e.type == "window_closed"]
    assert [(w["index"], w["exercises"]) for w in closed] == [(0, 3), (1, 0)]
    assert closed[1]["told"] and closed[1]["rate"] == 0.0
    assert entries[-1].type == "exercise_counted" and entries[-1].data["window"] == 2
    assert m.exercise_total == 5


def test_a_pause_stops_session_time_and_closes_no_window():
    m, _ = fresh()
    m.start(at(0))
    m.exercise(at(10), 1, None, "")
    m.pause(at(20))
    assert m.tick(at(100), source="server") == []  # paused: time does not pass
    m.resume(at(200))
    assert m.active_seconds(at(200).timestamp()) == pytest.approx(20)
    entries = m.tick(at(211), source="server")
    closed = [e for e in entries if e.type == "window_closed"]
    assert len(closed) == 1 and closed[0].data["exercises"] == 1
    assert closed[0].at == at(210)  # 30 s of session time, 180 s of pause later


def test_a_paused_session_counts_a_late_exercise_from_before_the_pause_only():
    m, _ = fresh()
    m.start(at(0))
    m.pause(at(20))
    # A live pencil weighed at 19 s, its post overtaken by the pause: it is counted, at the
    # pause's session time, in the window the pause holds open.
    entries, counted = m.exercise(at(20), 1, None, at(19).isoformat())
    assert counted and [e.type for e in entries] == ["exercise_counted"]
    assert entries[0].data["window"] == 0 and entries[0].data["active_seconds"] == 20
    # One weighed during the pause is not.
    assert m.exercise(at(25), 1, None, at(21).isoformat()) == ([], False)
    assert m.status == "paused" and m.exercise_total == m.window_exercises == 1
    m.resume(at(200))
    closed = [e.data for e in m.tick(at(211), source="server") if e.type == "window_closed"]
    assert [w["exercises"] for w in closed] == [1]


def test_the_session_finishes_at_its_length_and_counts_nothing_after():
    m, _ = fresh(session_minutes=1.0)
    m.start(at(0))
    entries, counted = m.exercise(at(75), 1, None, "")
    assert not counted
    assert types(entries)[-1] == "finished" and m.status == "finished"
    assert entries[-1].data["reason"] == "session length reached"
    with pytest.raises(SessionStateError, match="the session is finished"):
        m.exercise(at(80), 1, None, "")


def test_stop_closes_the_window_running_and_ends_the_session():
    m, _ = fresh()
    m.start(at(0))
    m.exercise(at(40), 2, None, "")
    entries = m.stop(at(50), "done")
    assert types(entries)[-1] == "stopped"
    closed = [e.data for e in entries if e.type == "window_closed"]
    assert len(closed) == 1  # window 0 closed when the exercise at 40 s came
    last = closed[0]
    assert (last["start"], last["end"], last["exercises"]) == (30.0, 50.0, 2)
    assert m.status == "finished" and m.elapsed() == pytest.approx(50)


def test_time_cannot_go_backwards():
    m, _ = fresh()
    m.start(at(10))
    m.exercise(at(20), 1, None, "")
    with pytest.raises(SessionStateError, match="backwards"):
        m.exercise(at(19), 1, None, "")


def test_override_holds_the_behaviour_and_the_learner_is_not_told():
    m, _ = fresh()
    m.start(at(0))
    entries = m.override(at(5), {"style": 4})
    assert types(entries) == ["clinician_override", "behaviour_changed"]
    assert entries[1].data["behaviour"]["style"] == 4 and entries[1].data["reason"] == "override"
    told = m.engine.learner.windows_told
    m.tick(at(95), source="server")
    assert m.engine.learner.windows_told == told
    assert m.engine.behaviour[0] == 4
    m.clear_override(at(96))
    m.tick(at(125), source="server")  # the window the override ran in teaches nothing
    assert m.engine.learner.windows_told == told
    m.tick(at(155), source="server")
    assert m.engine.learner.windows_told == told + 1
    with pytest.raises(SessionStateError, match="no clinician override"):
        m.clear_override(at(126))


def test_unknown_override_parameter_is_named():
    m, _ = fresh()
    m.start(at(0))
    with pytest.raises(ValueError, match="unknown parameters \\['voice'\\]"):
        m.override(at(1), {"voice": 2})


@pytest.mark.parametrize("since_stored", [False, True])
def test_an_input_that_fails_halfway_leaves_the_machine_as_it_was(monkeypatch, since_stored):
    m, _ = fresh()
    m.start(at(0))
    m.exercise(at(5), 1, None, "e5")
    stored = json.loads(json.dumps(m.to_json()))  # the service stores it after every input
    twin = SessionMachine.from_json(json.loads(json.dumps(stored)))
    if since_stored:  # an input since the state was stored: the failure goes back to after it
        m.exercise(at(10), 1, None, "e10")
        twin.exercise(at(10), 1, None, "e10")
    close_window, closed = m.engine.close_window, []

    def second_close_fails(*args, **kwargs):
        if closed:
            raise AdaptationError("the learner failed")
        closed.append(1)
        return close_window(*args, **kwargs)

    monkeypatch.setattr(m.engine, "close_window", second_close_fails)
    with pytest.raises(AdaptationError):
        m.exercise(at(65), 1, None, "e65")  # the first window closes, the second fails
    assert json.loads(json.dumps(m.to_json())) == json.loads(json.dumps(twin.to_json()))
    assert types(m.exercise(at(65), 1, None, "e65")[0]) == types(
        twin.exercise(at(65), 1, None, "e65")[0]
    )
    assert json.loads(json.dumps(m.to_json())) == json.loads(json.dumps(twin.to_json()))


def test_inputs_in_the_wrong_state_say_why():
    m, _ = fresh()
    with pytest.raises(SessionStateError, match="cannot pause: the session is created"):
        m.pause(at(0))
    m.start(at(0))
    with pytest.raises(SessionStateError, match="cannot start: the session is running"):
        m.start(at(1))
    m.abort(at(2), "patient unwell")
    with pytest.raises(SessionStateError, match="aborted"):
        m.exercise(at(3), 1, None, "")


def act(m, action, when, count):
    if action == "exercise":
        return m.exercise(when, count, 6.0 * count, when.isoformat())[0]
    if action == "late":  # from a live bridge's spool, perhaps from before a pause
        return m.exercise(when, count, None, (when - timedelta(seconds=4 * count)).isoformat())[0]
    if action == "tick":
        return m.tick(when, source="server")
    if action == "override":
        return m.override(when, {"distance": count})
    if action == "clear":
        return m.clear_override(when)
    if action == "note":
        return m.record(when, "note", {"text": "ok"})
    return getattr(m, action)(when)


ACTIONS = st.lists(
    st.tuples(
        st.sampled_from(
            [
                "exercise",
                "exercise",
                "exercise",
                "late",
                "tick",
                "pause",
                "resume",
                "override",
                "clear",
                "freeze",
                "unfreeze",
                "note",
            ]
        ),
        st.floats(0.5, 40),
        st.integers(1, 3),
    ),
    max_size=60,
)


@settings(max_examples=60, deadline=None)
@given(actions=ACTIONS, learner=st.sampled_from(["pgrl", "thompson", "random"]), stop=st.booleans())
def test_replaying_the_inputs_gives_the_same_log_and_state(actions, learner, stop):
    created = json.loads(json.dumps(CREATED))
    created["learner"] = learner
    created["settings"]["gate"] = "auto"
    m = machine_for(created)
    log = [Entry("created", T0, created, True)]
    log += m.start(at(0))
    t = 0.0
    for action, step, count in actions:
        t += step
        with contextlib.suppress(SessionStateError):  # refused: nothing changes or is logged
            log += act(m, action, at(t), count)
    if stop and not m.ended:
        log += m.stop(at(t + 1), "done")
    stored = [Entry(e.type, e.at, json.loads(json.dumps(e.data))) for e in log]
    machine, entries = replay(stored)
    assert [(e.type, e.at, json.loads(json.dumps(e.data))) for e in entries] == [
        (e.type, e.at, e.data) for e in stored
    ]
    assert json.loads(json.dumps(machine.to_json())) == json.loads(json.dumps(m.to_json()))

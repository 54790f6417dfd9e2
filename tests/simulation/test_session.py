"""Whole simulated sessions: windows, time per level, reproducibility."""

from __future__ import annotations

import json
import math

import pytest

from app.adaptation.errors import AdaptationError
from app.adaptation.learners import learners_for
from app.adaptation.protocols import EXERCISE_PROTOCOLS, PROTOCOLS
from app.adaptation.rng import generator
from app.simulation.cohorts import builtin_cohort
from app.simulation.patient import SimulatedPatient
from app.simulation.session import SessionSettings, run_session

# The learners the scale protocols offer (their parameters are ordinal).
EXERCISE_LEARNERS = sorted(learners_for(PROTOCOLS["tapus-exp1"].space("extrovert")))


def patients(cohort: str, count: int, seed: int = 0) -> list[SimulatedPatient]:
    sampled = builtin_cohort(cohort)
    rng = generator(seed)
    return [sampled.sample(rng) for _ in range(count)]


def session(protocol, patient, learner, *, minutes=5.0, window=30.0, seed=1, **settings):
    return run_session(
        PROTOCOLS[protocol],
        patient,
        learner,
        settings=SessionSettings(minutes=minutes, window_seconds=window, **settings),
        learner_rng=generator(seed),
        noise_rng=generator(seed + 1000),
    )


@pytest.mark.parametrize("protocol", EXERCISE_PROTOCOLS)
def test_oracle_runs_the_preferred_behaviour_in_every_window(protocol):
    group = patients("mixed", 8, seed=3)
    assert {p.personality for p in group} == {"extrovert", "introvert"}
    for patient in group:
        s = session(protocol, patient, "oracle")
        space = PROTOCOLS[protocol].space(patient.personality)
        assert s.preferred == patient.preference(space)
        assert all(w.behaviour == s.preferred for w in s.windows)
        assert s.final == s.preferred
        assert all(s.final_matches().values())
        assert s.time_in_preferred() == {name: 1.0 for name in space.names}


@pytest.mark.parametrize("learner", EXERCISE_LEARNERS)
@pytest.mark.parametrize("protocol", EXERCISE_PROTOCOLS)
def test_seconds_at_level_add_up_to_the_session_for_every_parameter(learner, protocol):
    for patient in patients("tapus2008", 3, seed=5):
        s = session(protocol, patient, learner, minutes=4.0)
        at = s.seconds_at_level()
        assert set(at) == set(s.space.names)
        for levels in at.values():
            assert sum(levels.values()) == pytest.approx(4.0 * 60.0)
        assert s.seconds == pytest.approx(240.0)
        for shares in s.shares_at_level().values():
            assert sum(shares.values()) == pytest.approx(1.0)
            assert all(0.0 <= share <= 1.0 for share in shares.values())


@pytest.mark.parametrize("learner", EXERCISE_LEARNERS)
def test_exercises_are_the_sum_over_windows(learner):
    patient = patients("tapus2008", 1, seed=6)[0]
    s = session("tapus-exp1", patient, learner)
    assert s.exercises == sum(w.exercises for w in s.windows)
    assert s.to_json()["exercises"] == s.exercises
    assert s.exercises > 0


@pytest.mark.parametrize(
    ("minutes", "window", "lengths"),
    [
        (1.25, 30.0, [30.0, 30.0, 15.0]),
        (1.0, 25.0, [25.0, 25.0, 10.0]),
        (2.0, 30.0, [30.0, 30.0, 30.0, 30.0]),
        (1.5, 60.0, [60.0, 30.0]),
    ],
)
def test_windows_cover_the_session_with_a_short_last_one(minutes, window, lengths):
    patient = patients("tapus2008", 1, seed=2)[0]
    s = session("tapus-exp1", patient, "thompson", minutes=minutes, window=window)
    assert [w.end - w.start for w in s.windows] == pytest.approx(lengths)
    assert s.windows[0].start == 0.0
    assert s.windows[-1].end == pytest.approx(minutes * 60.0)
    for before, after in zip(s.windows, s.windows[1:], strict=False):
        assert after.start == before.end
    assert [w.index for w in s.windows] == list(range(len(lengths)))


def test_a_window_under_half_the_nominal_length_is_not_told_to_the_learner():
    patient = patients("tapus2008", 1, seed=2)[0]
    # 70 s in 30 s windows: the last window is 10 s, a third of a window
    s = session("tapus-exp1", patient, "thompson", minutes=70 / 60)
    assert [w.told for w in s.windows] == [True, True, False]
    # 75 s: the last window is 15 s, exactly half, and counts
    s = session("tapus-exp1", patient, "thompson", minutes=1.25)
    assert [w.told for w in s.windows] == [True, True, True]


@pytest.mark.parametrize("learner", EXERCISE_LEARNERS)
def test_same_seeds_give_identical_sessions(learner):
    patient = patients("mixed", 1, seed=4)[0]
    first = session("tapus-exp2", patient, learner, seed=9)
    second = session("tapus-exp2", patient, learner, seed=9)
    assert json.dumps(first.to_json()) == json.dumps(second.to_json())


def test_different_noise_gives_different_counts():
    patient = patients("tapus2008", 1, seed=4)[0]
    first = session("tapus-exp1", patient, "fixed", seed=1)
    second = session("tapus-exp1", patient, "fixed", seed=2)
    assert [w.exercises for w in first.windows] != [w.exercises for w in second.windows]


@pytest.mark.parametrize("protocol", EXERCISE_PROTOCOLS)
def test_fixed_learner_never_changes_behaviour(protocol):
    for patient in patients("mixed", 6, seed=8):
        s = session(protocol, patient, "fixed", gate_mode="off")
        initial = s.space.initial()
        assert all(w.behaviour == initial for w in s.windows)
        assert s.final == initial
        at = s.seconds_at_level()
        for name, level in zip(s.space.names, initial, strict=True):
            assert at[name] == {level: pytest.approx(s.seconds)}


def test_time_in_preferred_of_the_fixed_learner_is_all_or_nothing():
    for patient in patients("mixed", 10, seed=12):
        s = session("tapus-exp1", patient, "fixed")
        for name, share in s.time_in_preferred().items():
            index = s.space.names.index(name)
            expected = 1.0 if s.space.initial()[index] == s.preferred[index] else 0.0
            assert share == pytest.approx(expected)


def test_oracle_counts_track_the_patient_model():
    # With the preferred behaviour all session there is no distraction and the count's mean
    # is rate * integral of the fatigue curve; averaged over many noise seeds it is close.
    patient = patients("tapus2008", 1, seed=1)[0]
    space = PROTOCOLS["tapus-exp1"].space(patient.personality)
    preferred = patient.preference(space)
    expected = patient.expected(space, preferred, 0.0, 300.0, -math.inf)
    totals = [session("tapus-exp1", patient, "oracle", seed=s).exercises for s in range(40)]
    mean = sum(totals) / len(totals)
    # variance per session at most mean + k * mean**2 (Gamma factor drawn per window)
    spread = math.sqrt((expected + patient.overdispersion * expected**2) / len(totals))
    assert abs(mean - expected) < 4 * spread


def test_random_behaviour_costs_exercises_against_the_oracle():
    # the random learner picks a new behaviour every window, mostly not the preferred one and
    # with a distraction after each change: fewer exercises than the oracle with the same noise
    patient = patients("tapus2008", 1, seed=3)[0]
    oracle = session("tapus-exp1", patient, "oracle", minutes=15.0)
    rand = session("tapus-exp1", patient, "random", minutes=15.0, gate_mode="off")
    assert len({w.behaviour for w in rand.windows}) > 5
    assert rand.exercises < oracle.exercises


@pytest.mark.parametrize(
    "settings",
    [
        {"minutes": 0},
        {"minutes": -5},
        {"minutes": 2000},
        {"window_seconds": 0.5},
        {"minutes": 0.5, "window_seconds": 60},
        {"gate_mode": "fixed"},
        {"gate_mode": "sometimes"},
    ],
)
def test_bad_session_settings_are_refused(settings):
    with pytest.raises(AdaptationError):
        SessionSettings(**settings)

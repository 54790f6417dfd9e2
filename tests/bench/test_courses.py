"""Several sessions per patient, the population prior, drift: the benchmark and the engine."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.thompson import Thompson
from app.adaptation.prior import POPULATION_RATE_SHAPE
from app.adaptation.tapus import TAPUS_EXP1
from app.bench.adaptation import PatientSeeds, Visit, run_benchmark, run_course
from app.simulation.cohorts import builtin_cohort
from app.simulation.patient import SimulatedPatient
from app.simulation.session import SessionSettings


def bench(cohort="tapus2008", patients=6, learners=("thompson", "fixed"), **kw):
    return {
        r["learner"]: r
        for r in run_benchmark(
            protocol="tapus-exp1",
            learners=list(learners),
            cohort=builtin_cohort(cohort),
            patients=patients,
            seed=kw.pop("seed", 3),
            settings=SessionSettings(minutes=kw.pop("minutes", 8.0)),
            **kw,
        )
    }


def test_one_session_by_default_keeps_todays_output():
    plain = bench(patients=3, minutes=3.0)
    assert "efficiency_by_session" not in plain["thompson"]
    course = bench(patients=3, minutes=3.0, sessions=2)
    # The first session of a course is today's session, number for number.
    assert course["thompson"]["efficiency_by_session"][0] == plain["thompson"]["efficiency"]
    assert course["thompson"]["efficiency"] == plain["thompson"]["efficiency"]
    assert len(course["fixed"]["final_match_rate_by_session"]) == 2


def test_a_second_session_starts_from_the_first_and_does_better():
    r = bench(sessions=3, patients=10)
    first, second, third = r["thompson"]["efficiency_by_session"]
    assert second > first and third > first
    fixed = r["fixed"]["efficiency_by_session"]
    assert all(t > f for t, f in zip(r["thompson"]["efficiency_by_session"], fixed, strict=True))


def test_a_population_prior_starts_where_the_populations_patients_did_best():
    space = TAPUS_EXP1.space("extrovert")
    others = [
        run_course("tapus-exp1", "thompson", [Visit(patient(style=3), seed)], SETTINGS, None)[0]
        for seed in seeds(6, base=60)
    ]
    options = Thompson.population_options(space, [o.learnt for o in others])
    # How fast such patients are, too: the mean of their rates, as wide as their spread.
    rates = [o.learnt["rate"] for o in others]
    assert options["prior"]["rate"] == pytest.approx(np.mean(rates))
    assert 0 < options["prior"]["rate_shape"] <= POPULATION_RATE_SHAPE
    first = run_course(
        "tapus-exp1", "thompson", [Visit(patient(3), seeds(1)[0])], SETTINGS, None, options
    )
    assert first[0].windows[0].behaviour[0] == 3  # the style the population preferred
    r = bench(patients=4, learners=("thompson",), population=4, minutes=3.0)["thompson"]
    assert r["population"] == 4 and len(r["efficiency_by_session"]) == 1


def test_weak_preferences_not_worse_than_not_adapting():
    # Where the behaviour barely matters, every change costs exercises: the learner must see
    # that (the smoke test of the issue; the 200-patient figures are in docs/adaptation.md).
    r = bench("weak-preferences", patients=12, minutes=15.0, seed=5)
    assert r["thompson"]["efficiency"] >= r["fixed"]["efficiency"]


def test_bad_course_arguments_are_refused():
    with pytest.raises(AdaptationError, match="sessions"):
        bench(sessions=0)
    with pytest.raises(AdaptationError, match="population"):
        bench(population=-1)
    with pytest.raises(AdaptationError, match="--drift-after 3 must be below --sessions 3"):
        bench(sessions=3, drift_after=3)
    with pytest.raises(AdaptationError, match="--drift-after needs --sessions 2 or more"):
        bench(sessions=1, drift_after=1)


SETTINGS = SessionSettings()


def seeds(n, base=40):
    return [PatientSeeds(*np.random.SeedSequence(base + k).spawn(3)) for k in range(n)]


# Seven patients' days (seed bases 70-76), three sessions each.
COURSE_DAYS = [seeds(3, base=base) for base in range(70, 77)]


def patient(style):
    return SimulatedPatient(
        extraversion=18,
        preferred={"style": style, "distance": 1, "speed": 3},
        sensitivity={"style": 0.4, "distance": 0.1, "speed": 0.2},
        rate=30.0,
        fatigue=0.015,
        distraction_drop=0.3,
        distraction_seconds=8,
        overdispersion=0.02,
        pencil_grams=6.0,
    )


def test_a_patient_whose_preferred_style_changes_is_followed_within_the_session():
    before, after = patient(style=1), patient(style=4)
    day = seeds(3)
    visits = [
        Visit(before, day[0]),
        Visit(dataclasses.replace(before, rate=27.0), day[1]),
        Visit(after, day[2]),  # between sessions 2 and 3 the style moved to the far end
    ]
    course = run_course("tapus-exp1", "thompson", visits, SETTINGS, None)
    space = TAPUS_EXP1.space("extrovert")
    assert course[1].final[0] == 1
    third = course[2]
    assert third.windows[0].behaviour[0] == 1  # it starts from what it learnt ...
    assert third.final[0] == 4  # ... and ends at the new preference
    late = [w.behaviour[0] for w in third.windows[-10:]]
    assert late.count(4) >= 7
    assert third.learnt["marginals"] is not None and space.names[0] == "style"


def test_the_paper_check_is_a_probability_over_seeds():
    from app.bench.adaptation import paper_check

    result = paper_check(
        protocol="tapus-exp1",
        learner="pgrl",
        cohort=builtin_cohort("tapus2008"),
        seeds=3,
        first_seed=1,
        settings=SessionSettings(minutes=3.0, hold="policy"),
    )
    assert sum(result["counts"].values()) == 3
    assert 0.0 <= result["probability_10_of_11"] <= 1.0 and result["hold"] == "policy"


def test_holding_the_policy_runs_pgrls_policy_not_its_last_trial():
    from app.adaptation.engine import Engine
    from app.adaptation.gate import Gate
    from app.adaptation.rng import generator

    space = TAPUS_EXP1.space("extrovert")
    engine = Engine.create(
        space,
        "pgrl",
        generator(3),
        window_seconds=30,
        gate=Gate(mode="fixed", threshold=1.0),
        hold="policy",
    )
    assert engine.behaviour == (2, 1, 1)  # PGRL's first perturbed trial
    engine.close_window(exercises=20, start=0, end=30)  # far above the threshold: hold
    assert not engine.trial
    # The policy has not moved (an iteration is 3 trials): the robot holds it, not the trial.
    assert engine.behaviour == engine.learner.best() == space.initial() == (1, 1, 1)


def test_a_one_level_change_of_style_is_followed_and_an_unchanged_patient_is_not_doubted():
    followed = 0
    for day in COURSE_DAYS:
        before = patient(style=2)
        same = run_course(
            "tapus-exp1", "thompson", [Visit(before, day[0]), Visit(before, day[1])], SETTINGS, None
        )
        assert same[1].final[0] == 2
        # The unchanged patient's second session stays on the style it learnt nearly throughout.
        assert [w.behaviour[0] for w in same[1].windows].count(2) >= 25
        moved = run_course(
            "tapus-exp1",
            "thompson",
            [Visit(before, day[0]), Visit(patient(style=3), day[1])],
            SETTINGS,
            None,
        )
        assert moved[1].windows[0].behaviour[0] == 2  # it starts from what it learnt ...
        followed += moved[1].final[0] == 3  # ... and follows the one-level change
    # Versions 3 and 4 followed it on all seven days, version 5 on five (docs/adaptation.md);
    # the draw without the doubt and the neighbours on one.
    assert followed >= 5


def test_an_unchanged_patient_is_handed_on_as_surely_as_the_first_session_knew_them():
    # Each session guards its own choices against a change (the neighbours' share, the
    # uniform mixed in); version 3 handed that guard on inside its posterior, so the style's
    # weight fell session after session (0.978, 0.902, 0.872 on the first of these days)
    # though nothing changed.
    same = patient(style=2)
    for days in COURSE_DAYS:
        course = run_course(
            "tapus-exp1", "thompson", [Visit(same, d) for d in days], SETTINGS, None
        )
        handed = [sum(session.learnt["marginals"]["style"][1]) for session in course]
        assert all(session.final[0] == 2 for session in course)
        assert handed[0] > 0.7 and handed[2] > handed[0] - 0.06

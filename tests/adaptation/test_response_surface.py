"""response-surface: a quadratic reward surface over every window, behaviours as offsets."""

import json

import numpy as np
import pytest

from app.adaptation.checks import check_learner
from app.adaptation.errors import AdaptationError
from app.adaptation.learners import learner_from_json, learners_for, make_learner
from app.adaptation.learners.base import Counted
from app.adaptation.learners.response_surface import ResponseSurface, fit_surface
from app.adaptation.mitsunaga import SPACE, robot_interaction
from app.adaptation.rng import generator
from app.adaptation.tapus import TAPUS_EXP1

# A participant's surface by hand: a top per parameter, rewards falling 15 per epsilon^2
# around it, and behaviours whose rewards differ by far more than any parameter moves them.
TOP = {
    "intimate_distance": 0.26,
    "personal_distance": 0.65,
    "social_distance": 1.30,
    "gaze_meeting_ratio": 0.40,
    "waiting_time": 0.80,
    "motion_speed": 1.15,
}
OFFSET = {"hug": 400.0, "monologue": 100.0, "ask_if_cute": 250.0}


def reward(behaviour, context, rng):
    values = SPACE.as_dict(behaviour)
    r = OFFSET.get(context["key"], 200.0) + float(rng.normal(0.0, 10.0))
    for name in context["active_parameters"]:
        r -= 15.0 * ((values[name] - TOP[name]) / SPACE[name].step) ** 2
    return r


def window(index, seed=5):
    context = robot_interaction(seed, index)
    return context, Counted(0, 10.0 * index, 10.0 * (index + 1), context)


def run(learner, windows, start=0, rng=None):
    rng = rng or np.random.default_rng(1)
    for k in range(start, start + windows):
        context, counted = window(k)
        learner.tell(reward(learner.ask(), context, rng), counted)
    return learner


def distance_to_top(learner):
    best = SPACE.as_dict(learner.best())
    return {n: abs(best[n] - TOP[n]) / SPACE[n].step for n in SPACE.names}


def test_it_keeps_the_learner_contract():
    check_learner(ResponseSurface, SPACE)


def test_it_is_not_offered_for_the_scale_protocols_ordinal_levels():
    with pytest.raises(AdaptationError, match="searches continuous parameters, not ordinal ones"):
        ResponseSurface(TAPUS_EXP1.space("extrovert"), generator(0))


def test_it_climbs_a_hand_built_surface_to_its_top_through_the_behaviours_offsets():
    learner = ResponseSurface(SPACE, generator(2))
    before = distance_to_top(learner)
    assert min(before.values()) >= 1.0
    run(learner, 180)
    after = distance_to_top(learner)
    # Every parameter ends within half a step of its top, the hug's distance (used in one
    # window in ten) included.
    assert all(after[n] < 0.5 for n in SPACE.names), after


def test_a_window_moves_only_the_parameters_its_behaviour_used():
    learner = ResponseSurface(SPACE, generator(3))
    rng = np.random.default_rng(2)
    for k in range(60):
        context, counted = window(k)
        before = SPACE.as_dict(learner.best())
        learner.tell(reward(learner.ask(), context, rng), counted)
        after = SPACE.as_dict(learner.best())
        moved = {n for n in SPACE.names if after[n] != before[n]}
        assert moved <= set(context["active_parameters"]), context["key"]
    # The hug's distance moved, on hugs only.
    assert learner.best()[0] != SPACE.initial()[0]


def test_the_offsets_take_the_behaviours_differences_off_the_slopes():
    # Rewards differ only by behaviour: the surface has no slope to climb.
    rows = np.array([[k % 3, *SPACE.initial(), OFFSET[list(OFFSET)[k % 3]]] for k in range(60)])
    rng = np.random.default_rng(0)
    n = len(SPACE)
    values = np.array(SPACE.initial()) / np.array([p.step for p in SPACE.parameters])
    tried = values + rng.choice([-1.0, 1.0], size=(60, n))
    mean, _, residuals = fit_surface(
        rows[:, 0].astype(int),
        np.ones((60, n)),
        tried,
        rows[:, -1],
        np.ones(60),
        values,
        behaviours=3,
        noise=10.0,
        slope_sd=30.0,
        curvature_mean=-30.0,
        curvature_sd=10.0,
    )
    # The offsets' differences are the behaviours' (their level shares the curvature's
    # prior: every +-1 epsilon probe lies at the same squared distance).
    assert mean[:3] - mean[1] == pytest.approx([300.0, 0.0, 150.0], abs=5.0)
    assert np.abs(mean[3 : 3 + n]).max() < 1.0
    assert np.abs(residuals).max() < 15.0


def test_its_state_is_json_and_a_restored_learner_continues_identically():
    learner = run(ResponseSurface(SPACE, generator(4)), 40)
    saved = json.loads(json.dumps(learner.to_json(), allow_nan=False))
    restored = learner_from_json(SPACE, saved)
    assert restored.to_json() == learner.to_json()
    a, b = np.random.default_rng(9), np.random.default_rng(9)
    for k in range(40, 70):
        context, counted = window(k)
        trial = learner.ask()
        assert restored.ask() == trial
        assert learner.tell(reward(trial, context, a), counted) == restored.tell(
            reward(trial, context, b), counted
        )
    assert restored.to_json() == learner.to_json()


def test_the_registry_makes_it_by_name_and_offers_it_for_mitsunaga_only():
    learner = make_learner("response-surface", SPACE, generator(0))
    assert isinstance(learner, ResponseSurface)
    assert "response-surface" in learners_for(SPACE)
    assert "response-surface" not in learners_for(TAPUS_EXP1.space("introvert"))


def test_bad_options_are_refused_with_the_reason():
    for options, word in (
        ({"probe": 0}, "probe"),
        ({"half_life": -1}, "half_life"),
        ({"curvature_mean": 5}, "curvature_mean"),
        ({"confidence": -1}, "confidence"),
        ({"memory": 1}, "memory"),
        ({"steps": 3}, "steps"),
    ):
        with pytest.raises(AdaptationError, match=word):
            ResponseSurface(SPACE, generator(0), **options)

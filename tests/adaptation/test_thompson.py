"""The Thompson-sampling learner: its posterior, its choices, its state."""

import json

import numpy as np
import pytest

from app.adaptation.checks import check_learner
from app.adaptation.errors import AdaptationError
from app.adaptation.learners import learner_from_json, make_learner
from app.adaptation.learners.thompson import Thompson
from app.adaptation.rng import generator
from app.adaptation.space import ContinuousParameter, Space
from app.adaptation.tapus import TAPUS_EXP1, TAPUS_EXP2

EXTROVERT = TAPUS_EXP1.space("extrovert")


def rate(behaviour, preferred=(3, 2, 3), sensitivity=(0.4, 0.1, 0.2), base=15.0):
    factor = 1.0
    for level, pref, s in zip(behaviour, preferred, sensitivity, strict=True):
        factor *= (1 - s) ** abs(level - pref)
    return base * factor


def test_without_data_every_level_is_equally_likely_to_be_preferred():
    learner = make_learner("thompson", EXTROVERT, generator(0))
    preference = learner.summary()["preference"]
    assert preference["style"] == pytest.approx([0.25] * 4)
    assert preference["distance"] == pytest.approx([1 / 3] * 3)


def test_posterior_finds_a_clear_preference_from_exact_counts():
    learner = make_learner("thompson", EXTROVERT, generator(1))
    # Expected counts for each style at distance 2, speed 3: style 3 is clearly best.
    for style in (1, 2, 3, 4, 3, 2, 3, 4):
        learner.observe((style, 2, 3), rate((style, 2, 3)))
    preference = learner.summary()["preference"]["style"]
    assert int(np.argmax(preference)) + 1 == 3
    assert preference[2] > 0.9
    assert learner.best()[0] == 3


def test_learns_the_preferred_behaviour_from_noisy_counts():
    learner = make_learner("thompson", EXTROVERT, generator(2))
    noise = generator(3)
    for _ in range(60):
        behaviour = learner.ask()
        learner.tell(float(noise.poisson(rate(behaviour))))
    assert learner.best()[0] == 3  # the parameter that matters most
    assert learner.best() in {(3, d, s) for d in (1, 2, 3) for s in (2, 3)}


def test_gentle_moves_one_level_per_window():
    learner = make_learner("thompson", EXTROVERT, generator(4), gentle=True)
    noise = generator(5)
    previous = learner.start
    for _ in range(40):
        behaviour = learner.ask()
        assert all(abs(a - b) <= 1 for a, b in zip(behaviour, previous, strict=True))
        learner.tell(float(noise.poisson(rate(behaviour, preferred=(4, 3, 3)))))
        previous = behaviour


def test_unordered_levels_count_as_one_step_apart():
    space = TAPUS_EXP2.space("introvert")  # voice is categorical (Tapus Table IV)
    learner = make_learner("thompson", space, generator(6))
    voice = space["voice"]
    assert voice.ordered is False
    table = learner.log_factor[0]
    # A hypothesis with peak 1: levels 2, 3 and 4 lose the same share of the rate.
    row = table[(learner.peaks[0] == 1) & (learner.sensitivity[0] > 0)][0]
    assert row[0] == 0.0
    assert row[1] == row[2] == row[3] < 0


def test_refuses_continuous_spaces_and_bad_options():
    space = Space((ContinuousParameter("gaze", "Gaze", low=0, high=1, step=0.1, initial=0.5),))
    with pytest.raises(AdaptationError, match="ordinal"):
        make_learner("thompson", space, generator(0))
    with pytest.raises(AdaptationError, match="gentle"):
        make_learner("thompson", EXTROVERT, generator(0), gentle="yes")
    with pytest.raises(AdaptationError, match="temper"):
        make_learner("thompson", EXTROVERT, generator(0), temper=-1)


def test_same_seed_same_choices_and_json_round_trip():
    def run(learner, steps, noise):
        out = []
        for _ in range(steps):
            b = learner.ask()
            out.append(b)
            learner.tell(float(noise.poisson(rate(b))))
        return out

    a = make_learner("thompson", EXTROVERT, generator(7))
    noise_a = generator(8)
    first = run(a, 10, noise_a)
    b = make_learner("thompson", EXTROVERT, generator(7))
    noise_b = generator(8)
    assert run(b, 10, noise_b) == first
    b = learner_from_json(EXTROVERT, json.loads(json.dumps(b.to_json())))
    assert run(a, 10, noise_a) == run(b, 10, noise_b)
    assert a.to_json() == b.to_json()


@pytest.mark.parametrize(
    ("space", "options"),
    [
        (EXTROVERT, {}),
        (TAPUS_EXP2.space("introvert"), {"gentle": True, "temper": 1.0}),
    ],
    ids=["tapus-exp1", "tapus-exp2-voices-gentle"],
)
def test_thompson_keeps_the_learner_contract(space, options):
    check_learner(Thompson, space, options=options)


def test_the_gate_does_not_bind_thompson_unless_asked_and_says_so():
    from app.adaptation.engine import Engine
    from app.adaptation.gate import Gate

    space = TAPUS_EXP1.space("extrovert")
    for heed, trial in ((False, True), (True, False)):
        engine = Engine.create(
            space,
            "thompson",
            generator(3),
            window_seconds=30,
            gate=Gate(mode="fixed", threshold=1.0),
            heed_gate=heed,
        )
        outcome = engine.close_window(exercises=20, start=0, end=30)  # far above: the gate holds
        assert engine.trial is trial and outcome.adapting is trial
        if heed:
            assert outcome.gate_message.startswith("holding the current behaviour")
        else:
            assert outcome.gate_message.startswith("adapting: thompson changes only when it pays")


def test_a_population_prior_knows_how_fast_patients_like_this_one_are():
    from app.adaptation.prior import population_prior

    flat = make_learner("thompson", EXTROVERT, generator(0)).marginals()
    rates = [20.0, 30.0, 40.0, 25.0, 35.0]
    prior = population_prior(EXTROVERT, [flat] * 5, rates)
    # The mean rate, and a Gamma shape from the spread between patients (more in
    # tests/adaptation/test_prior_population.py).
    assert prior["rate"] == 30.0 and prior["rate_shape"] == pytest.approx(25.7, abs=0.1)
    # A rate from only some of the patients would be an aggregate of fewer than the tables'.
    assert "rate" not in population_prior(EXTROVERT, [flat] * 5, rates[:2])
    learner = make_learner("thompson", EXTROVERT, generator(0), prior=prior)
    assert learner.base_shape == prior["rate_shape"] and learner.base_mean == pytest.approx(30.0)
    # A slow patient is not taken for one whose preferences changed: the rate is not theirs.
    for _ in range(6):
        learner.observe((1, 1, 1), 1.0)
    assert not learner.surprised


def test_a_bad_population_rate_is_refused():
    from app.adaptation.prior import population_prior

    flat = make_learner("thompson", EXTROVERT, generator(0)).marginals()
    good = population_prior(EXTROVERT, [flat] * 2, [20.0, 30.0])
    for bad, message in (
        ({**good, "rate_shape": 0}, "rate_shape must be a positive number"),
        ({key: v for key, v in good.items() if key != "rate"}, "rate_shape needs its rate"),
    ):
        with pytest.raises(AdaptationError, match=message):
            make_learner("thompson", EXTROVERT, generator(0), prior=bad)

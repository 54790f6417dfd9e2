"""Thompson's information-directed choice (``choice`` "ids") and the version-2 logs."""

import json
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from app.adaptation.errors import AdaptationError
from app.adaptation.learners import make_learner
from app.adaptation.learners.thompson import SENSITIVITIES, Thompson, ThompsonV2
from app.adaptation.rng import generator
from app.adaptation.tapus import TAPUS_EXP1
from app.sessions.machine import Entry
from app.sessions.service import replay_mismatches

EXTROVERT = TAPUS_EXP1.space("extrovert")
FIXTURES = Path(__file__).parents[1] / "sessions" / "fixtures"
RATE = 15.0  # exercises per minute counted at the current behaviour


def hypothesis(peak: int, sensitivity: float) -> int:
    """A parameter's hypothesis index: (peak, sensitivity) in the learner's grid order."""
    return (peak - 1) * len(SENSITIVITIES) + SENSITIVITIES.index(sensitivity)


def doubted_distance(learner: Thompson) -> Thompson:
    """Style 3 and speed 3 known; distance 1 or 2 equally likely, 10 % a level either way.

    The learner runs (3, 1, 3) and counts RATE there, so each hypothesis' fresh rate is
    what explains RATE: the current behaviour alone cannot tell the two apart.
    """
    posterior = np.zeros(learner.shape)
    base = np.zeros(learner.shape)
    for peak, rate in ((1, RATE), (2, RATE / 0.9)):
        h = (hypothesis(3, 0.4), hypothesis(peak, 0.1), hypothesis(3, 0.2))
        posterior[h] = 0.5
        base[h] = rate
    learner.posterior = posterior
    learner.base_by_hypothesis = base.ravel()
    learner.windows = 6
    learner.current = (3, 1, 3)
    return learner


def test_the_directed_choice_tests_a_doubted_weak_parameter():
    learner = doubted_distance(Thompson(EXTROVERT, generator(0), choice="ids"))
    # Staying tells nothing; moving the style or the speed away costs 40 % or 20 % and
    # tells no more than the distance's own level 2, which costs at most 10 %.
    assert learner.ask() == (3, 2, 3)


def test_the_directed_choice_holds_a_behaviour_known_to_be_best():
    learner = doubted_distance(Thompson(EXTROVERT, generator(0), choice="ids"))
    known = np.zeros(learner.shape)
    known[hypothesis(3, 0.4), hypothesis(1, 0.1), hypothesis(3, 0.2)] = 1.0
    learner.posterior = known
    assert learner.ask() == (3, 1, 3)


def test_with_a_carried_prior_the_learner_samples_and_an_unknown_choice_is_refused():
    first = make_learner("thompson", EXTROVERT, generator(1))  # "ids" by default
    for count in (8, 7, 9, 6):
        first.ask()
        first.tell(count)
    options = Thompson.patient_options(EXTROVERT, first.learnt())
    # Sampling consumes the learner's random stream; the directed choice does not.
    carried = Thompson(EXTROVERT, generator(2), choice="ids", **options)
    before = carried.rng.bit_generator.state
    carried.ask()
    carried.tell(7)
    carried.ask()
    assert carried.rng.bit_generator.state != before
    fresh = Thompson(EXTROVERT, generator(2), choice="ids")
    before = fresh.rng.bit_generator.state
    fresh.ask()
    fresh.tell(7)
    fresh.ask()
    assert fresh.rng.bit_generator.state == before
    # A patient counting far below their carried rate is doubted: chosen by information.
    doubted = Thompson(EXTROVERT, generator(2), choice="ids", **options)
    for _ in range(4):
        doubted.ask()
        doubted.tell(3)
    before = doubted.rng.bit_generator.state
    doubted.ask()
    assert doubted.rng.bit_generator.state == before
    with pytest.raises(AdaptationError, match="choice must be one of sample, ids"):
        Thompson(EXTROVERT, generator(0), choice="greedy")
    with pytest.raises(AdaptationError, match="choice"):
        ThompsonV2(EXTROVERT, generator(0), choice="ids")  # version 2 had no such option


@pytest.mark.parametrize("which", [0, 1], ids=["first", "from-its-prior"])
def test_a_version_2_log_still_replays_with_version_2(which):
    session = json.loads((FIXTURES / "thompson_v2_logs.json").read_text())["sessions"][which]
    log = [Entry(e["type"], datetime.fromisoformat(e["at"]), e["data"]) for e in session["log"]]
    assert log[0].data["learner_version"] == 2
    machine, mismatches = replay_mismatches(log, session["state"])
    assert mismatches == []
    assert type(machine.engine.learner) is ThompsonV2


def test_the_sample_choice_is_version_2s_window_for_window():
    new = Thompson(EXTROVERT, generator(5), choice="sample")
    old = ThompsonV2(EXTROVERT, generator(5))
    noise = generator(6)
    for _ in range(20):
        behaviour = new.ask()
        assert old.ask() == behaviour
        count = float(noise.poisson(12.0 if behaviour[0] == 2 else 7.0))
        new.tell(count)
        old.tell(count)
    assert new.best() == old.best()

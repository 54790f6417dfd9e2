"""pgrl-baseline: PGRL's sign groups per parameter, on rewards less a per-behaviour mean."""

import pytest

from app.adaptation.checks import check_learner
from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Counted
from app.adaptation.learners.behaviour_baseline import BehaviourBaseline
from app.adaptation.learners.pgrl import partial_derivative
from app.adaptation.mitsunaga import SPACE
from app.adaptation.rng import generator
from app.adaptation.tapus import TAPUS_EXP1


@pytest.mark.parametrize(
    "space", [SPACE, TAPUS_EXP1.space("extrovert")], ids=["mitsunaga", "tapus"]
)
def test_it_keeps_the_learner_contract_on_continuous_and_ordinal_spaces(space):
    check_learner(BehaviourBaseline, space)


def window(key, active, t=0.0):
    return Counted(0, t, t + 10.0, {"key": key, "active_parameters": list(active)})


def test_a_behaviour_moves_only_the_parameters_it_used_by_its_own_baseline():
    learner = BehaviourBaseline(SPACE, generator(3), trials=2, eta=0.5, baseline_rate=0.5)
    hug = ("intimate_distance", "gaze_meeting_ratio", "waiting_time", "motion_speed")
    start = list(learner.policy)
    # The first hug sets the hug's baseline only; a monologue's rewards (far lower) set
    # their own and never reach the hug's distance.
    learner.ask()
    assert learner.tell(400.0, window("hug", hug)) is None
    for reward in (100.0, 90.0, 110.0):
        learner.ask()
        learner.tell(reward, window("monologue", ("social_distance", "gaze_meeting_ratio")))
    assert learner.policy[0] == start[0]
    assert len(learner.evidence[0]) == 0
    # Two more hugs: the advantages are 420 - 400 and 380 - 410 (the baseline moved half way).
    signs = []
    for reward in (420.0, 380.0):
        trial = learner.ask()
        signs.append(int(trial[0] > start[0]) - int(trial[0] < start[0]))
        record = learner.tell(reward, window("hug", hug))
    groups = {
        s: [a for s2, a in zip(signs, (20.0, -30.0), strict=True) if s2 == s] for s in (1, 0, -1)
    }
    means = [sum(g) / len(g) if g else None for g in groups.values()]
    expected = start[0] + 0.075 * ((d := partial_derivative(*means)) > 0) - 0.075 * (d < 0)
    assert record["stepped"]["intimate_distance"]["after"] == pytest.approx(expected)
    assert learner.policy[0] == pytest.approx(SPACE.parameters[0].clip(expected))
    # The social distance was used by monologues only: it waits for its own evidence.
    assert "social_distance" not in record["stepped"]


def test_bad_options_are_refused_with_the_reason():
    for options, word in (
        ({"trials": 1}, "trials"),
        ({"eta": 0}, "eta"),
        ({"baseline_rate": 2}, "baseline_rate"),
    ):
        with pytest.raises(AdaptationError, match=word):
            BehaviourBaseline(SPACE, generator(0), **options)

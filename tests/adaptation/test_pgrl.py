"""PGRL as in Tapus 2008 Fig. 4: hand-computed iterations and the edge cases."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.adaptation.checks import check_learner
from app.adaptation.errors import AdaptationError
from app.adaptation.learners import learner_from_json, make_learner
from app.adaptation.learners.pgrl import PGRL, normalised_step, partial_derivative, sign_averages
from app.adaptation.mitsunaga import MITSUNAGA_PROXEMICS
from app.adaptation.rng import generator
from app.adaptation.space import ContinuousParameter, OrdinalParameter, Space
from app.adaptation.tapus import TAPUS_EXP1

THREE = Space(
    tuple(
        OrdinalParameter(name=n, title=n, labels=("a", "b", "c", "d"), initial=2)
        for n in ("x", "y", "z")
    )
)


def test_one_iteration_computed_by_hand():
    pgrl = make_learner("pgrl", THREE, generator(0), perturbations=3)
    # Force the three trials so the arithmetic below is exact.
    pgrl.trials = [(3, 2, 1), (2, 2, 2), (1, 3, 2)]
    assert pgrl.ask() == (3, 2, 1)
    assert pgrl.tell(10) is None
    assert pgrl.ask() == (2, 2, 2)
    assert pgrl.tell(6) is None
    assert pgrl.ask() == (1, 3, 2)
    record = pgrl.tell(8)
    # x: +10, 0:6, -:8 -> 10-8 = 2.  y: 0 group mean(10, 6) = 8 ties + group 8 -> not "best",
    # no - group -> plus - zero = 0.  z: - group 10, 0 group mean(6, 8) = 7 -> zero - minus = -3.
    assert record["averages"]["x"] == {"plus": 10, "zero": 6, "minus": 8}
    assert record["averages"]["y"] == {"plus": 8, "zero": 8, "minus": None}
    assert record["averages"]["z"] == {"plus": None, "zero": 7, "minus": 10}
    assert record["gradient"] == [2.0, 0.0, -3.0]
    norm = math.sqrt(13)
    assert record["step"] == pytest.approx([2 / norm, 0.0, -3 / norm])
    assert record["policy_after"] == pytest.approx([2 + 2 / norm, 2.0, 2 - 3 / norm])
    assert record["behaviour_after"] == [3, 2, 1]
    assert pgrl.best() == (3, 2, 1)
    assert record["iteration"] == 1


def test_unperturbed_best_gives_zero():
    assert partial_derivative(plus=5, zero=9, minus=7) == 0.0


def test_tie_with_unperturbed_is_not_best_and_compares_perturbed_groups():
    # Avg0 == Avg+ > Avg-: the paper's strict ">" fails, so A = Avg+ - Avg-.
    assert partial_derivative(plus=9, zero=9, minus=7) == 2.0
    assert partial_derivative(plus=7, zero=9, minus=9) == -2.0


def test_empty_groups():
    assert partial_derivative(plus=None, zero=4, minus=None) == 0.0
    assert partial_derivative(plus=6, zero=None, minus=None) == 0.0
    assert partial_derivative(plus=None, zero=None, minus=3) == 0.0
    assert partial_derivative(plus=6, zero=4, minus=None) == 2.0
    assert partial_derivative(plus=None, zero=4, minus=6) == -2.0
    assert partial_derivative(plus=6, zero=None, minus=4) == 2.0
    # Unperturbed beats the only perturbed group that ran.
    assert partial_derivative(plus=3, zero=4, minus=None) == 0.0


def test_sign_averages_groups_by_sign():
    signs = np.array([[1, 0], [1, -1], [0, -1]])
    rewards = np.array([4.0, 8.0, 3.0])
    assert sign_averages(signs, rewards) == [(6.0, 3.0, None), (None, 4.0, 5.5)]


def test_all_zero_gradient_does_not_move_or_divide_by_zero():
    step = normalised_step(np.zeros(3), 1.0, np.ones(3))
    assert step.tolist() == [0.0, 0.0, 0.0]
    pgrl = make_learner("pgrl", THREE, generator(1), perturbations=4)
    for _ in range(4):
        pgrl.ask()
        record = pgrl.tell(5)  # every trial equally good
    assert record["gradient"] == [0.0, 0.0, 0.0]
    assert pgrl.best() == (2, 2, 2)


def test_step_is_eta_long_in_epsilon_units():
    step = normalised_step(np.array([3.0, 4.0]), 2.0, np.array([0.5, 0.1]))
    assert step.tolist() == pytest.approx([3 / 5 * 2 * 0.5, 4 / 5 * 2 * 0.1])


def test_clipped_perturbation_counts_as_unperturbed():
    space = TAPUS_EXP1.space("extrovert")  # starts at Id=1 for every parameter
    pgrl = make_learner("pgrl", space, generator(3), perturbations=3)
    pgrl.trials = [(1, 1, 1), (2, 1, 1), (1, 2, 1)]
    for reward in (4, 9, 4):
        pgrl.ask()
        record = pgrl.tell(reward)
    # style: the +1 trial did better than the two that stayed (including any clipped -1).
    assert record["perturbations"] == [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    assert record["averages"]["style"] == {"plus": 9, "zero": 4, "minus": None}
    assert record["gradient"] == [5.0, 0.0, 0.0]
    assert pgrl.best() == (2, 1, 1)


def test_policy_never_leaves_the_space():
    space = TAPUS_EXP1.space("introvert")
    pgrl = make_learner("pgrl", space, generator(5), perturbations=2, eta=3.0)
    for _ in range(40):
        behaviour = pgrl.ask()
        pgrl.tell(-sum(behaviour))  # pushes every parameter down against the lower end
    assert pgrl.policy.tolist() == [1.0, 1.0, 1.0]


def test_trials_are_neighbours_of_the_current_behaviour():
    space = TAPUS_EXP1.space("extrovert")
    rng = generator(11)
    pgrl = make_learner("pgrl", space, generator(12))
    for _ in range(60):
        base = pgrl.best()
        trial = pgrl.ask()
        assert all(abs(t - b) <= 1 for t, b in zip(trial, base, strict=True))
        pgrl.tell(float(rng.poisson(10)))


def test_converges_on_a_known_continuous_function():
    space = Space(
        (
            ContinuousParameter("a", "a", low=0.0, high=2.0, step=0.1, initial=0.3),
            ContinuousParameter("b", "b", low=0.0, high=1.0, step=0.05, initial=0.9),
        )
    )
    target = np.array([1.4, 0.25])
    scale = np.array([0.1, 0.05])
    pgrl = make_learner("pgrl", space, generator(2), perturbations=10, eta=1.0)
    for _ in range(10 * 40):
        x = np.array(pgrl.ask())
        pgrl.tell(-float(np.sum(((x - target) / scale) ** 2)))
    # Each step is one epsilon long, so it ends within about a step of the optimum.
    assert np.abs((np.array(pgrl.best()) - target) / scale).max() <= 1.5


def test_bad_options_are_named():
    with pytest.raises(AdaptationError, match="perturbations"):
        make_learner("pgrl", THREE, generator(0), perturbations=0)
    with pytest.raises(AdaptationError, match="eta"):
        make_learner("pgrl", THREE, generator(0), eta=-1)
    with pytest.raises(AdaptationError, match="no option 'speed'"):
        make_learner("pgrl", THREE, generator(0), speed=3)


def test_tell_without_ask_and_non_finite_rewards_are_refused():
    pgrl = make_learner("pgrl", THREE, generator(0))
    with pytest.raises(AdaptationError, match="without ask"):
        pgrl.tell(1.0)
    pgrl.ask()
    with pytest.raises(AdaptationError, match="finite"):
        pgrl.tell(float("nan"))


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rewards=st.lists(st.integers(0, 30), min_size=1, max_size=25),
    split=st.integers(0, 25),
)
def test_json_round_trip_continues_identically(seed, rewards, split):
    space = TAPUS_EXP1.space("extrovert")
    a = make_learner("pgrl", space, generator(seed))
    b = make_learner("pgrl", space, generator(seed))
    split = min(split, len(rewards))
    for r in rewards[:split]:
        a.ask()
        a.tell(r)
        b.ask()
        b.tell(r)
    a.ask()
    b.ask()  # an open window survives the round trip too
    b = learner_from_json(space, json.loads(json.dumps(b.to_json())))
    for r in rewards[split:]:
        assert a.ask() == b.ask()
        assert a.tell(r) == b.tell(r)
    assert a.to_json() == b.to_json()


@pytest.mark.parametrize(
    ("space", "options"),
    [
        (TAPUS_EXP1.space("extrovert"), {}),
        (THREE, {"perturbations": 2, "eta": 2.0}),
        (MITSUNAGA_PROXEMICS.space("extrovert"), {"perturbations": 4}),
    ],
    ids=["tapus-exp1", "ordinal-k2", "mitsunaga-continuous"],
)
def test_pgrl_keeps_the_learner_contract(space, options):
    check_learner(PGRL, space, options=options)

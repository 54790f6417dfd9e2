"""The reference learners keep the contract every learner keeps."""

import pytest

from app.adaptation.checks import check_learner
from app.adaptation.errors import AdaptationError
from app.adaptation.learners import make_learner
from app.adaptation.learners.baselines import Fixed, Oracle, Random
from app.adaptation.mitsunaga import MITSUNAGA_PROXEMICS
from app.adaptation.rng import generator
from app.adaptation.tapus import TAPUS_EXP1

SPACES = {
    "tapus-exp1": TAPUS_EXP1.space("introvert"),
    "mitsunaga-continuous": MITSUNAGA_PROXEMICS.space("extrovert"),
}


@pytest.mark.parametrize("space", SPACES.values(), ids=SPACES.keys())
@pytest.mark.parametrize("cls", [Fixed, Random])
def test_fixed_and_random_keep_the_learner_contract(cls, space):
    check_learner(cls, space)


@pytest.mark.parametrize("space", SPACES.values(), ids=SPACES.keys())
def test_the_oracle_keeps_the_learner_contract(space):
    check_learner(Oracle, space, options={"preferred": space.as_dict(space.initial())})


def test_the_oracle_needs_the_preferred_behaviour():
    with pytest.raises(AdaptationError, match="only simulated patients"):
        make_learner("oracle", SPACES["tapus-exp1"], generator(0))

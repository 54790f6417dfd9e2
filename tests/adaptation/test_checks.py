"""register_learner refuses an incomplete learner; check_learner catches a broken one."""

from types import MappingProxyType

import numpy as np
import pytest

from app.adaptation.checks import LearnerCheckFailed, check_learner
from app.adaptation.errors import AdaptationError
from app.adaptation.learners import LEARNERS, check_learner_class, register_learner
from app.adaptation.learners.baselines import Fixed, Random
from app.adaptation.registry import Registry
from app.adaptation.tapus import TAPUS_EXP1

SPACE = TAPUS_EXP1.space("extrovert")


class Climber(Random):
    """A sound learner of a third party's: random, but settles where it was rewarded best."""

    name = "climber"
    summary_line = "the best-rewarded of random behaviours"

    def __init__(self, space, rng, **options):
        super().__init__(space, rng, **options)
        self.top = (-1.0, list(self.start))

    def _learn(self, behaviour, reward, counted):
        if reward > self.top[0]:
            self.top = (reward, list(behaviour))

    def best(self):
        return tuple(self.top[1])

    def _state(self):
        return {**super()._state(), "top": list(self.top)}

    def _restore(self, state):
        super()._restore(state)
        self.top = (float(state["top"][0]), list(state["top"][1]))


def test_one_registration_makes_a_sound_learner_available_by_name():
    check_learner(Climber, SPACE)
    registry = Registry("learner", check_learner_class)  # not the app's: tests share that one
    registry.register(Climber)
    assert registry.named("climber") is Climber
    with pytest.raises(AdaptationError, match="already registered"):
        registry.register(Climber)


class Fidgety(Climber):
    name = "fidgety"

    def ask(self):
        self._pending = None  # a new choice on every call
        return super().ask()


class Forgetful(Climber):
    name = "forgetful"

    def _state(self):
        return super(Climber, self)._state()  # leaves out where it stands

    def _restore(self, state):
        Random._restore(self, state)


class Global(Climber):
    name = "global"

    def _choose(self):
        # Draws from numpy's global generator, not the one handed in.
        return tuple(int(np.random.randint(1, p.size + 1)) for p in self.space.parameters)


class Numpy(Climber):
    name = "numpy"

    def _state(self):
        return {**super()._state(), "top": [self.top[0], np.array(self.top[1])]}


class Lenient(Climber):
    name = "lenient"

    def tell(self, reward, counted=None):
        if self._pending is None:
            self.ask()
        return super().tell(reward, counted)


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        (Fidgety, "ask\\(\\) changed before tell\\(\\)"),
        (Forgetful, "restored at window 1, it continued differently"),
        (Global, "the same seed and rewards gave a different session"),
        (Numpy, "is not plain JSON"),
        (Lenient, "tell\\(\\) before ask\\(\\) was accepted"),
    ],
    ids=lambda v: v.name if isinstance(v, type) else None,
)
def test_check_learner_says_what_a_broken_learner_gets_wrong(cls, message):
    with pytest.raises(LearnerCheckFailed, match=message):
        check_learner(cls, SPACE)


class Unfinished(Climber):
    name = "unfinished"
    best = None  # type: ignore[assignment]


class Abstract(Fixed.__mro__[1]):  # Learner itself, without _choose, _learn and best
    name = "abstract"
    summary_line = "nothing"


class TakesStart(Climber):
    name = "takes-start"
    option_defaults = MappingProxyType({"start": None})


class Quiet(Climber):
    name = "quiet"
    summary_line = ""


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        (dict, "must be a subclass of Learner"),
        (Abstract, "does not implement _choose, _learn, best"),
        (type("Bad", (Climber,), {"name": "Bad Name"}), "learner name 'Bad Name' must be"),
        (TakesStart, "'start' is every learner's option already"),
        (Quiet, "needs a summary_line"),
        (Fixed, "'fixed' is already registered"),
    ],
    ids=lambda v: v.__name__ if isinstance(v, type) else None,
)
def test_register_learner_refuses_an_incomplete_class_and_keeps_the_registry(cls, message):
    before = dict(LEARNERS)
    with pytest.raises(AdaptationError, match=message):
        register_learner(cls)
    assert dict(LEARNERS) == before

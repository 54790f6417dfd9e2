"""Reference learners: the fixed behaviour, random choice, and the oracle."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Counted, Learner
from app.adaptation.space import Behaviour, OrdinalParameter, Space


class Fixed(Learner):
    """The starting behaviour for the whole session: what a non-adaptive robot does."""

    name = "fixed"
    summary_line = "the initial behaviour all session (no adaptation)"

    def _choose(self) -> Behaviour:
        return self.start

    def _learn(self, behaviour: Behaviour, reward: float, counted: Counted | None) -> None:
        return None

    def best(self) -> Behaviour:
        return self.start


class Random(Learner):
    """A fresh uniformly random behaviour every window."""

    name = "random"
    summary_line = "a uniformly random behaviour every window"

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        self.last: Behaviour = self.start

    def _choose(self) -> Behaviour:
        values: list[int | float] = []
        for p in self.space.parameters:
            if isinstance(p, OrdinalParameter):
                values.append(int(self.rng.integers(1, p.size + 1)))
            else:
                values.append(float(self.rng.uniform(p.low, p.high)))
        self.last = tuple(values)
        return self.last

    def _learn(self, behaviour: Behaviour, reward: float, counted: Counted | None) -> None:
        return None

    def best(self) -> Behaviour:
        return self.last

    def _state(self) -> dict[str, Any]:
        return {"last": list(self.last)}

    def _restore(self, state: dict[str, Any]) -> None:
        self.last = self.space.check(state["last"])


class Oracle(Learner):
    """Knows the (simulated) patient's preferred behaviour: the limit nothing can beat."""

    name = "oracle"
    summary_line = "the simulated patient's preferred behaviour (needs the preference)"
    option_defaults = MappingProxyType({"preferred": None})

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        if self.options["preferred"] is None:
            raise AdaptationError(
                "learner 'oracle' needs the patient's preferred behaviour (option 'preferred'); "
                "only simulated patients have one"
            )
        self.preferred = space.check(self.options["preferred"])
        self.options["preferred"] = list(self.preferred)

    def _choose(self) -> Behaviour:
        return self.preferred

    def _learn(self, behaviour: Behaviour, reward: float, counted: Counted | None) -> None:
        return None

    def best(self) -> Behaviour:
        return self.preferred

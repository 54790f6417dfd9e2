"""The learners, by name."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.adaptation.errors import UnknownNameError
from app.adaptation.learners.base import Learner
from app.adaptation.learners.baselines import Fixed, Oracle, Random
from app.adaptation.learners.pgrl import PGRL
from app.adaptation.learners.thompson import Thompson
from app.adaptation.space import Space

LEARNERS: dict[str, type[Learner]] = {
    cls.name: cls for cls in (PGRL, Thompson, Fixed, Random, Oracle)
}


def learner_class(name: str) -> type[Learner]:
    try:
        return LEARNERS[name]
    except KeyError:
        raise UnknownNameError("learner", name, list(LEARNERS)) from None


def make_learner(name: str, space: Space, rng: np.random.Generator, **options: Any) -> Learner:
    """A new learner of the named kind over ``space``."""
    return learner_class(name)(space, rng, **options)


def learner_from_json(space: Space, data: dict[str, Any]) -> Learner:
    return learner_class(str(data.get("learner"))).from_json(space, data)


__all__ = ["LEARNERS", "Learner", "learner_class", "learner_from_json", "make_learner"]

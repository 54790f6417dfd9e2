"""The learners, by name: each is one module and one ``register_learner`` line here."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.adaptation.learners.base import Learner, check_learner_class, unsupported_kinds
from app.adaptation.learners.baselines import Fixed, Oracle, Random
from app.adaptation.learners.behaviour_baseline import BehaviourBaseline
from app.adaptation.learners.pgrl import PGRL
from app.adaptation.learners.thompson import Thompson
from app.adaptation.registry import Registry
from app.adaptation.space import Space

LEARNERS: Registry[type[Learner]] = Registry("learner", check_learner_class)


def register_learner(cls: type[Learner]) -> type[Learner]:
    """Make ``cls`` available by its name; refuses a taken name or an incomplete class."""
    return LEARNERS.register(cls)


# In this order in `attune bench adaptation --learner all` and the API's list.
register_learner(PGRL)
register_learner(Thompson)
register_learner(BehaviourBaseline)
register_learner(Fixed)
register_learner(Random)
register_learner(Oracle)


def learner_class(name: str) -> type[Learner]:
    return LEARNERS.named(name)


def learners_for(space: Space) -> list[str]:
    """The learners that can search every parameter of ``space``, in registration order."""
    return [name for name, cls in LEARNERS.items() if not unsupported_kinds(cls, space)]


def unsupported_reason(name: str, space: Space, protocol: str) -> str | None:
    """Why learner ``name`` cannot run ``protocol``'s ``space`` (None if it can), with the
    learners that can."""
    missing = unsupported_kinds(learner_class(name), space)
    if not missing:
        return None
    usable = [n for n in learners_for(space) if n != "oracle"]
    return (
        f"learner {name!r} searches {' and '.join(learner_class(name).supports)} parameters "
        f"only; protocol {protocol!r} has {' and '.join(missing)} ones. Learners for it: "
        + ", ".join(usable)
    )


def make_learner(name: str, space: Space, rng: np.random.Generator, **options: Any) -> Learner:
    """A new learner of the named kind over ``space``."""
    return learner_class(name)(space, rng, **options)


def learner_from_json(space: Space, data: dict[str, Any]) -> Learner:
    return learner_class(str(data.get("learner"))).from_json(space, data)


__all__ = [
    "LEARNERS",
    "Learner",
    "check_learner_class",
    "learner_class",
    "learner_from_json",
    "learners_for",
    "make_learner",
    "register_learner",
    "unsupported_reason",
]

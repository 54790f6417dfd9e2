"""The learners, by name: each is one module and one ``register_learner`` line here."""

from __future__ import annotations

from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Learner, check_learner_class, unsupported_kinds
from app.adaptation.learners.baselines import Fixed, Oracle, Random
from app.adaptation.learners.behaviour_baseline import BehaviourBaseline
from app.adaptation.learners.pgrl import PGRL
from app.adaptation.learners.response_surface import ResponseSurface
from app.adaptation.learners.thompson import Thompson, ThompsonV2, ThompsonV3, ThompsonV4
from app.adaptation.learners.thompson_v1 import ThompsonV1
from app.adaptation.registry import Registry
from app.adaptation.space import Space

LEARNERS: Registry[type[Learner]] = Registry("learner", check_learner_class)
# Earlier versions of registered learners, by (name, version): hidden from every list, they
# replay the sessions recorded with them.
OLD_LEARNERS: dict[tuple[str, int], type[Learner]] = {}


def register_learner(cls: type[Learner]) -> type[Learner]:
    """Make ``cls`` available by its name; refuses a taken name or an incomplete class."""
    return LEARNERS.register(cls)


def register_old_learner(cls: type[Learner]) -> type[Learner]:
    """Keep an earlier version of a registered learner for the sessions recorded with it."""
    name = check_learner_class(cls)
    current = LEARNERS.named(name)
    if cls.version >= current.version or (name, cls.version) in OLD_LEARNERS:
        raise AdaptationError(
            f"learner {name!r} version {cls.version} is not an earlier, unregistered version "
            f"(the current one is {current.version})"
        )
    OLD_LEARNERS[(name, cls.version)] = cls
    return cls


# In this order in `attune bench adaptation --learner all` and the API's list.
register_learner(PGRL)
register_learner(Thompson)
register_learner(BehaviourBaseline)
register_learner(ResponseSurface)
register_learner(Fixed)
register_learner(Random)
register_learner(Oracle)
register_old_learner(ThompsonV1)
register_old_learner(ThompsonV2)
register_old_learner(ThompsonV3)
register_old_learner(ThompsonV4)


def learner_class(name: str, version: int | None = None) -> type[Learner]:
    """The named learner: its current version, or the one given (a recorded session's)."""
    cls = LEARNERS.named(name)
    if version is None or version == cls.version:
        return cls
    try:
        return OLD_LEARNERS[(name, version)]
    except KeyError:
        raise AdaptationError(f"learner {name!r} has no version {version!r}") from None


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


def make_learner(
    name: str, space: Space, rng: np.random.Generator, version: int | None = None, **options: Any
) -> Learner:
    """A new learner of the named kind (and version, by default the current) over ``space``."""
    return learner_class(name, version)(space, rng, **options)


def learner_from_json(space: Space, data: dict[str, Any]) -> Learner:
    # A state without a version is from before versions: every learner's version 1.
    return learner_class(str(data.get("learner")), data.get("version", 1)).from_json(space, data)


def session_option_learners() -> dict[str, list[str]]:
    """Every option a session's settings may set, and the learners that take it."""
    owners: dict[str, list[str]] = {}
    for name, cls in LEARNERS.items():
        for option in cls.session_options:
            owners.setdefault(option, []).append(name)
    return owners


__all__ = [
    "LEARNERS",
    "OLD_LEARNERS",
    "Learner",
    "check_learner_class",
    "learner_class",
    "learner_from_json",
    "learners_for",
    "make_learner",
    "register_learner",
    "register_old_learner",
    "session_option_learners",
    "unsupported_reason",
]

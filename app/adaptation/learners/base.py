"""The ask/tell interface every learner implements."""

from __future__ import annotations

import inspect
import json
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.registry import check_name
from app.adaptation.rng import rng_from_json, rng_to_json
from app.adaptation.space import Behaviour, Space


@dataclass(frozen=True)
class Counted:
    """What was counted in a closed window: exercises between ``start`` and ``end`` (seconds)."""

    exercises: int
    start: float
    end: float
    # What the protocol's schedule ran in the window (Mitsunaga 2008: the interaction
    # behaviour's "key" and its "active_parameters"), for a learner that weighs by it.
    context: Mapping[str, Any] | None = None

    @property
    def minutes(self) -> float:
        return (self.end - self.start) / 60.0


PARAMETER_KINDS = ("ordinal", "continuous")


def unsupported_kinds(cls: type[Learner], space: Space) -> list[str]:
    """The kinds of parameter in ``space`` that ``cls`` cannot search, in space order."""
    kinds = dict.fromkeys(p.kind for p in space.parameters)
    return [k for k in kinds if k not in cls.supports]


class Learner(ABC):
    """Chooses the behaviour for each window and learns from the window's reward.

    ``ask()`` gives the behaviour to run next and keeps giving the same one until
    ``tell(reward)`` closes that window. ``best()`` is the behaviour the learner would
    hold if it stopped exploring now. Options are keyword arguments listed in
    ``option_defaults``; ``start`` is the behaviour to begin from (the protocol's
    initial behaviour by default).
    """

    name: ClassVar[str]
    summary_line: ClassVar[str]
    # The parameter kinds the learner can search (space.py: OrdinalParameter.kind and
    # ContinuousParameter.kind); a space must hold only these.
    supports: ClassVar[tuple[str, ...]] = PARAMETER_KINDS
    option_defaults: ClassVar[Mapping[str, Any]] = MappingProxyType({})

    def __init__(
        self, space: Space, rng: np.random.Generator, *, start: Any = None, **options: Any
    ) -> None:
        unknown = set(options) - set(self.option_defaults)
        if unknown:
            known = ", ".join(["start", *self.option_defaults]) or "none"
            raise AdaptationError(
                f"learner {self.name!r} has no option {', '.join(map(repr, sorted(unknown)))}; "
                f"its options are: {known}"
            )
        missing = unsupported_kinds(type(self), space)
        if missing:
            raise AdaptationError(
                f"learner {self.name!r} searches {' and '.join(self.supports)} parameters, "
                f"not {' and '.join(missing)} ones"
            )
        self.space = space
        self.rng = rng
        self.start: Behaviour = space.initial() if start is None else space.check(start)
        self.options = {**self.option_defaults, **options}
        self._pending: Behaviour | None = None
        self.windows_told = 0

    @abstractmethod
    def _choose(self) -> Behaviour:
        """Pick the behaviour for the next window (called once per window)."""

    @abstractmethod
    def _learn(
        self, behaviour: Behaviour, reward: float, counted: Counted | None
    ) -> dict[str, Any] | None:
        """Take a closed window's reward; return an iteration record when one completes."""

    @abstractmethod
    def best(self) -> Behaviour:
        """The behaviour to hold when the robot stops exploring."""

    def ask(self) -> Behaviour:
        if self._pending is None:
            self._pending = self._choose()
        return self._pending

    def tell(self, reward: float, counted: Counted | None = None) -> dict[str, Any] | None:
        """Close the window opened by ``ask()``; returns an iteration record, if any.

        ``counted`` (the count and the window's span) lets a model-based learner weigh
        fatigue; without it the reward is taken as one window's count.
        """
        if self._pending is None:
            raise AdaptationError("tell() without ask(): no window is open")
        reward = float(reward)
        if not np.isfinite(reward):
            raise AdaptationError(f"reward must be a finite number, not {reward!r}")
        behaviour, self._pending = self._pending, None
        self.windows_told += 1
        return self._learn(behaviour, reward, counted)

    def observe(  # noqa: B027 - optional
        self, behaviour: Behaviour, reward: float, counted: Counted | None = None
    ) -> None:
        """Take the reward of a window the learner did not choose (the robot was holding)."""

    @property
    def surprised(self) -> bool:
        """Whether the learner wants to explore whatever the gate says (a changed patient)."""
        return False

    def summary(self) -> dict[str, Any]:
        """A small, JSON-ready description of where the learner stands."""
        return {
            "learner": self.name,
            "windows": self.windows_told,
            "best": self.space.as_dict(self.best()),
        }

    # --- state ------------------------------------------------------------------------

    def _state(self) -> dict[str, Any]:
        return {}

    def _restore(self, state: dict[str, Any]) -> None:  # noqa: B027 - optional
        """Set the fields that ``_state`` wrote."""

    def to_json(self) -> dict[str, Any]:
        return {
            "learner": self.name,
            "start": list(self.start),
            "options": dict(self.options),
            "rng": rng_to_json(self.rng),
            "pending": None if self._pending is None else list(self._pending),
            "windows_told": self.windows_told,
            "state": self._state(),
        }

    @classmethod
    def from_json(cls, space: Space, data: dict[str, Any]) -> Learner:
        if data.get("learner") != cls.name:
            raise AdaptationError(f"state is for learner {data.get('learner')!r}, not {cls.name!r}")
        learner = cls(space, rng_from_json(data["rng"]), start=data["start"], **data["options"])
        learner._pending = None if data["pending"] is None else space.check(data["pending"])
        learner.windows_told = int(data["windows_told"])
        learner._restore(data["state"])
        return learner


def check_learner_class(cls: object) -> str:
    """Refuse a class that does not declare what every learner declares; return its name."""
    if not (isinstance(cls, type) and issubclass(cls, Learner)):
        raise AdaptationError(
            f"a learner must be a subclass of Learner (ask, tell, best, to_json, from_json), "
            f"not {cls!r}"
        )
    name = check_name("learner", getattr(cls, "name", None))
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise AdaptationError(f"learner {name!r} does not implement {missing}")
    summary = getattr(cls, "summary_line", None)
    if not isinstance(summary, str) or not summary.strip():
        raise AdaptationError(f"learner {name!r} needs a summary_line (one line for --help)")
    supports = getattr(cls, "supports", None)
    if (
        not isinstance(supports, tuple)
        or not supports
        or any(k not in PARAMETER_KINDS for k in supports)
    ):
        raise AdaptationError(
            f"learner {name!r}: supports must be a tuple of {', '.join(PARAMETER_KINDS)}, "
            f"not {supports!r}"
        )
    defaults = cls.option_defaults
    if not isinstance(defaults, Mapping) or not all(isinstance(k, str) for k in defaults):
        raise AdaptationError(f"learner {name!r}: option_defaults must map names to values")
    if "start" in defaults:
        raise AdaptationError(f"learner {name!r}: 'start' is every learner's option already")
    try:
        json.dumps(dict(defaults), allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise AdaptationError(
            f"learner {name!r}: option defaults are not plain JSON: {exc}"
        ) from None
    return name

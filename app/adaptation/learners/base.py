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
    # Raised when a change would make a recorded session replay differently; the old class
    # stays registered as hidden (``register_old_learner``) for the logs it made.
    version: ClassVar[int] = 1
    # The options a session's settings may set, as {option: {"type": "integer" | "number" |
    # "boolean", "description": ..., bounds "ge", "gt", "le", "lt"}}: the API's settings
    # fields are built from them (app/sessions/schemas.py).
    session_options: ClassVar[Mapping[str, Mapping[str, Any]]] = MappingProxyType({})
    # Whether a finished session leaves something for the next (``patient_options``,
    # ``population_options``); a learner that does not starts every session fresh.
    carries_prior: ClassVar[bool] = False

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
    def heeds_gate(self) -> bool:
        """Whether the gate's hold stops the learner (else it weighs every change itself)."""
        return True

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

    # --- across sessions -------------------------------------------------------------

    def learnt(self) -> dict[str, Any]:
        """What a finished session leaves for the next (plain JSON): where it settled."""
        return {"learner": self.name, "best": list(self.best())}

    @classmethod
    def patient_options(cls, space: Space, last: dict[str, Any]) -> dict[str, Any]:
        """Options for a patient's next session, from their last session's ``learnt()``."""
        return {}

    @classmethod
    def population_options(cls, space: Space, others: list[dict[str, Any]]) -> dict[str, Any]:
        """Options for a first session, from other patients' finished ``learnt()``."""
        return {}

    # --- state ------------------------------------------------------------------------

    def _state(self) -> dict[str, Any]:
        return {}

    def _restore(self, state: dict[str, Any]) -> None:  # noqa: B027 - optional
        """Set the fields that ``_state`` wrote."""

    def to_json(self) -> dict[str, Any]:
        versioned = {} if self.version == 1 else {"version": self.version}
        return {
            "learner": self.name,
            **versioned,  # version 1 wrote none: its snapshots stay as they were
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
        if data.get("version", 1) != cls.version:
            raise AdaptationError(
                f"state is for {cls.name} version {data.get('version', 1)}, not {cls.version}"
            )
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
    version = getattr(cls, "version", None)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise AdaptationError(f"learner {name!r}: version must be a whole number >= 1")
    check_session_options(name, cls.session_options, defaults)
    try:
        json.dumps(dict(defaults), allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise AdaptationError(
            f"learner {name!r}: option defaults are not plain JSON: {exc}"
        ) from None
    return name


SESSION_OPTION_TYPES = ("integer", "number", "boolean")
SESSION_OPTION_KEYS = {"type", "description", "ge", "gt", "le", "lt"}


def check_session_options(name: str, session_options: object, defaults: Mapping[str, Any]) -> None:
    """Refuse session options that are not options of the learner or not well described."""
    if not isinstance(session_options, Mapping):
        raise AdaptationError(f"learner {name!r}: session_options must map options to specs")
    for option, spec in session_options.items():
        where = f"learner {name!r}: session option {option!r}"
        if option not in defaults:
            raise AdaptationError(f"{where} is not one of its options")
        if not isinstance(spec, Mapping) or set(spec) - SESSION_OPTION_KEYS:
            raise AdaptationError(f"{where} takes only {', '.join(sorted(SESSION_OPTION_KEYS))}")
        if spec.get("type") not in SESSION_OPTION_TYPES:
            raise AdaptationError(f"{where}: type must be one of {', '.join(SESSION_OPTION_TYPES)}")
        if not isinstance(spec.get("description"), str) or not spec["description"].strip():
            raise AdaptationError(f"{where} needs a description (it goes into the API's schema)")

"""One patient's adaptation: learner, reward and gate, advanced window by window."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.gate import Gate
from app.adaptation.learners import Learner, learner_from_json, make_learner
from app.adaptation.learners.base import Counted
from app.adaptation.reward import ExerciseRateReward
from app.adaptation.space import Behaviour, Space

# A window shorter than this share of the nominal length (cut by a pause or by the end of
# the session) is recorded but too short to judge a behaviour by; its trial runs again.
MIN_WINDOW_SHARE = 0.5
# What the robot runs while the gate holds: the last window's behaviour (the one that just
# worked), or the learner's own best, e.g. PGRL's policy rather than its last perturbed
# trial, which is the closest reading of Tapus 2008 (Sec. IV-B).
HOLDS = ("last", "policy")


@dataclass(frozen=True)
class WindowOutcome:
    """What one closed window did to the engine."""

    index: int
    start: float
    end: float
    behaviour: Behaviour
    trial: bool
    exercises: int
    rate: float
    adjusted_rate: float  # equal to rate: nothing is compensated (kept for older readers)
    reward: float
    told: bool
    adapting: bool
    threshold: float | None
    gate_message: str
    iteration: dict[str, Any] | None

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "start": self.start,
            "end": self.end,
            "behaviour": list(self.behaviour),
            "trial": self.trial,
            "exercises": self.exercises,
            "rate": self.rate,
            "adjusted_rate": self.adjusted_rate,
            "reward": self.reward,
            "told": self.told,
            "adapting": self.adapting,
            "threshold": self.threshold,
            "gate_message": self.gate_message,
            "iteration": self.iteration,
        }


class Engine:
    """Pure and deterministic: time is whatever the caller says it is (seconds from the start)."""

    def __init__(
        self,
        space: Space,
        learner: Learner,
        *,
        window_seconds: float,
        gate: Gate | None = None,
        reward: ExerciseRateReward | None = None,
        hold: str = "last",
    ) -> None:
        if isinstance(window_seconds, bool) or not window_seconds > 0:
            raise AdaptationError(f"window length must be positive, not {window_seconds!r}")
        if hold not in HOLDS:
            raise AdaptationError(f"hold must be one of {', '.join(HOLDS)}, not {hold!r}")
        self.hold = hold
        self.space = space
        self.learner = learner
        self.window_seconds = float(window_seconds)
        self.gate = gate or Gate()
        self.reward = reward or ExerciseRateReward(window_seconds=self.window_seconds)
        self.windows = 0
        self._current: Behaviour | None = None
        self._trial = False
        self._last: Behaviour | None = None
        self._forced: Behaviour | None = None
        self._imposed = False  # a clinician decided (part of) the running window

    @classmethod
    def create(
        cls,
        space: Space,
        learner: str,
        rng: np.random.Generator,
        *,
        window_seconds: float,
        gate: Gate | None = None,
        hold: str = "last",
        learner_version: int | None = None,
        **learner_options: Any,
    ) -> Engine:
        return cls(
            space,
            make_learner(learner, space, rng, learner_version, **learner_options),
            window_seconds=window_seconds,
            gate=gate,
            hold=hold,
            reward=ExerciseRateReward(window_seconds=float(window_seconds)),
        )

    @property
    def behaviour(self) -> Behaviour:
        """The behaviour for the window now running.

        While the gate holds, the robot keeps doing what it did in the last window: the
        patient is performing well with it (Tapus 2008, Sec. IV-B).
        """
        if self._current is None:
            self._imposed = self._forced is not None
            if self._forced is not None:
                self._trial, self._current = False, self._forced
            else:
                self._trial = self.adapting or self._last is None or self.learner.surprised
                held = self.learner.best() if self.hold == "policy" else self._last
                self._current = self.learner.ask() if self._trial else held
        return self._current

    @property
    def adapting(self) -> bool:
        """Whether the learner chooses the next window: the gate lets it, or it needs no gate."""
        return self.gate.adapting or not self.learner.heeds_gate

    def gate_message(self) -> str:
        """The gate's verdict, and that it does not bind a learner which weighs its changes."""
        message = self.gate.explain()
        if self.gate.adapting or self.learner.heeds_gate:
            return message
        return f"adapting: {self.learner.name} changes only when it pays (the gate says {message})"

    @property
    def last(self) -> Behaviour | None:
        """The behaviour of the last closed window."""
        return self._last

    @property
    def forced(self) -> Behaviour | None:
        """The behaviour a clinician imposed (an override, or learning frozen), if any."""
        return self._forced

    def force(self, behaviour: Behaviour | None) -> None:
        """Run ``behaviour`` from now on without learning from it; None gives control back.

        The running window changes too and is no longer a trial; the learner's open trial,
        if any, runs again once control is given back.
        """
        if behaviour is not None:
            behaviour = self.space.check(behaviour)
            self.behaviour  # noqa: B018 - the running window must exist to be changed
            self._current, self._trial, self._imposed = behaviour, False, True
        self._forced = behaviour

    @property
    def trial(self) -> bool:
        """Whether the running window is a learner's trial (else the robot is holding)."""
        self.behaviour  # noqa: B018 - opens the window if needed
        return self._trial

    def close_window(
        self,
        *,
        exercises: int,
        start: float,
        end: float,
        score: float | None = None,
        scored: bool = True,
        context: dict[str, Any] | None = None,
    ) -> WindowOutcome:
        """Close the running window with the exercises counted between ``start`` and ``end``.

        A protocol that scores windows itself (Mitsunaga 2008's body signals) gives the
        ``score``; ``scored=False`` says it had nothing to judge the window by. ``context``
        is what the protocol's schedule ran in the window, passed on to the learner.
        """
        behaviour, trial = self.behaviour, self._trial
        counted: Counted | None = None
        if score is None:
            rate, reward = self.reward.evaluate(exercises=exercises, start=start, end=end)
            counted = Counted(exercises, float(start), float(end), context)
        else:
            # A protocol that scores its windows itself (Mitsunaga 2008) counts no exercises.
            rate, reward = 0.0, float(score)
            if context is not None:
                counted = Counted(0, float(start), float(end), context)
        # Nobody learns from a window a clinician decided: it says what the clinician chose.
        told = (
            scored and not self._imposed and (end - start) >= MIN_WINDOW_SHARE * self.window_seconds
        )
        iteration = None
        if told:
            if trial:
                iteration = self.learner.tell(reward, counted)
            else:
                self.learner.observe(behaviour, reward, counted)
            self.gate.observe(rate if score is None else reward, start, end)
        outcome = WindowOutcome(
            index=self.windows,
            start=start,
            end=end,
            behaviour=behaviour,
            trial=trial,
            exercises=exercises,
            rate=rate,
            adjusted_rate=rate,
            reward=reward,
            told=told,
            adapting=self.adapting,
            threshold=self.gate.current_threshold(),
            gate_message=self.gate_message(),
            iteration=iteration,
        )
        self.windows += 1
        self._last, self._current = behaviour, None
        return outcome

    def summary(self) -> dict[str, Any]:
        return {
            "behaviour": self.space.as_dict(self.behaviour),
            "trial": self.trial,
            "adapting": self.adapting,
            "threshold": self.gate.current_threshold(),
            "gate_message": self.gate_message(),
            "windows": self.windows,
            "learner": self.learner.summary(),
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "space": self.space.to_json(),
            "window_seconds": self.window_seconds,
            "windows": self.windows,
            "current": None if self._current is None else list(self._current),
            "trial": self._trial,
            "last": None if self._last is None else list(self._last),
            "forced": None if self._forced is None else list(self._forced),
            "imposed": self._imposed,
            "learner": self.learner.to_json(),
            "gate": self.gate.to_json(),
            "reward": self.reward.to_json(),
            "hold": self.hold,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Engine:
        space = Space.from_json(data["space"])
        engine = cls(
            space,
            learner_from_json(space, data["learner"]),
            window_seconds=data["window_seconds"],
            gate=Gate.from_json(data["gate"]),
            reward=ExerciseRateReward.from_json(data["reward"]),
            hold=data.get("hold", "last"),
        )
        engine.windows = int(data["windows"])
        engine._current = None if data["current"] is None else space.check(data["current"])
        engine._trial = bool(data["trial"])
        engine._last = None if data["last"] is None else space.check(data["last"])
        engine._forced = None if data["forced"] is None else space.check(data["forced"])
        engine._imposed = bool(data["imposed"])
        return engine

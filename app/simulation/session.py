"""A whole adaptation session with a simulated patient, window by window, in memory."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.adaptation.engine import Engine, WindowOutcome
from app.adaptation.errors import AdaptationError
from app.adaptation.gate import Gate
from app.adaptation.protocol import Protocol
from app.adaptation.space import Behaviour, OrdinalParameter, Space
from app.simulation.patient import SimulatedPatient


@dataclass(frozen=True)
class SessionSettings:
    """How a simulated session runs; the defaults are the protocol's and the learner's."""

    minutes: float = 15.0
    window_seconds: float = 30.0
    gate_mode: str = "auto"
    threshold: float | None = None
    gate_fraction: float = 0.9
    hold: str = "last"

    def __post_init__(self) -> None:
        if not (isinstance(self.minutes, int | float) and 0 < self.minutes <= 24 * 60):
            raise AdaptationError(f"session length must be 0-1440 minutes, not {self.minutes!r}")
        if not (isinstance(self.window_seconds, int | float) and 1 <= self.window_seconds <= 3600):
            raise AdaptationError(
                f"window length must be 1-3600 seconds, not {self.window_seconds!r}"
            )
        if self.window_seconds > self.minutes * 60:
            # One window, cut short: the learner would run its first behaviour and never adapt.
            raise AdaptationError(
                f"a window is longer than the session: {self.window_seconds:g} s windows in a "
                f"{self.minutes:g}-minute session"
            )
        self.gate()  # validates the gate settings

    def gate(self) -> Gate:
        return Gate(mode=self.gate_mode, threshold=self.threshold, fraction=self.gate_fraction)


@dataclass(frozen=True)
class SimulatedSession:
    """What happened: every window, and where the learner ended."""

    protocol: str
    learner: str
    patient: SimulatedPatient
    space: Space
    preferred: Behaviour
    windows: tuple[WindowOutcome, ...]
    final: Behaviour
    learnt: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def exercises(self) -> int:
        return sum(w.exercises for w in self.windows)

    @property
    def seconds(self) -> float:
        return sum(w.end - w.start for w in self.windows)

    def seconds_at_level(self) -> dict[str, dict[int | float, float]]:
        """Per parameter, the seconds the robot spent at each level (Tapus Fig. 6-9)."""
        result: dict[str, dict[int | float, float]] = {n: {} for n in self.space.names}
        for w in self.windows:
            for name, value in zip(self.space.names, w.behaviour, strict=True):
                result[name][value] = result[name].get(value, 0.0) + (w.end - w.start)
        return result

    def shares_at_level(self) -> dict[str, dict[int | float, float]]:
        """Per parameter, the share of the session at each level; every level of an ordinal one."""
        total = self.seconds
        at = self.seconds_at_level()
        result = {}
        for p in self.space.parameters:
            levels = p.levels if isinstance(p, OrdinalParameter) else sorted(at[p.name])
            result[p.name] = {lv: at[p.name].get(lv, 0.0) / total for lv in levels}
        return result

    def time_in_preferred(self) -> dict[str, float]:
        total = self.seconds
        at = self.seconds_at_level()
        return {
            name: at[name].get(pref, 0.0) / total
            for name, pref in zip(self.space.names, self.preferred, strict=True)
        }

    def final_matches(self) -> dict[str, bool]:
        return {
            name: final == pref
            for name, final, pref in zip(self.space.names, self.final, self.preferred, strict=True)
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "protocol": self.protocol,
            "learner": self.learner,
            "patient": self.patient.to_json(),
            "preferred": self.space.as_dict(self.preferred),
            "final": self.space.as_dict(self.final),
            "exercises": self.exercises,
            "windows": [w.to_json() for w in self.windows],
        }


def play_windows(
    engine: Engine,
    patient: SimulatedPatient,
    *,
    settings: SessionSettings,
    noise_rng: np.random.Generator,
) -> list[WindowOutcome]:
    """The session's windows, the patient exercising under the engine's behaviour in each."""
    space = engine.space
    total = settings.minutes * 60.0
    count = math.ceil(total / settings.window_seconds - 1e-9)
    windows = []
    previous: Behaviour | None = None
    changed_at = -math.inf
    for index in range(count):
        start = index * settings.window_seconds
        end = min(total, start + settings.window_seconds)
        behaviour = engine.behaviour
        if previous is not None and behaviour != previous:
            changed_at = start
        exercises = patient.exercises(space, behaviour, start, end, changed_at, noise_rng)
        windows.append(engine.close_window(exercises=exercises, start=start, end=end))
        previous = behaviour
    return windows


def run_session(
    protocol: Protocol,
    patient: SimulatedPatient,
    learner: str,
    *,
    settings: SessionSettings,
    learner_rng: np.random.Generator,
    noise_rng: np.random.Generator,
    learner_options: dict[str, Any] | None = None,
) -> SimulatedSession:
    """Simulate one session: the engine picks behaviours, the patient exercises under them."""
    space = protocol.space(patient.personality)
    preferred = patient.preference(space)
    options = dict(learner_options or {})
    if learner == "oracle":
        options["preferred"] = list(preferred)
    engine = Engine.create(
        space,
        learner,
        learner_rng,
        window_seconds=settings.window_seconds,
        gate=settings.gate(),
        hold=settings.hold,
        **options,
    )
    windows = play_windows(engine, patient, settings=settings, noise_rng=noise_rng)
    return SimulatedSession(
        protocol=protocol.name,
        learner=learner,
        patient=patient,
        space=space,
        preferred=preferred,
        windows=tuple(windows),
        final=engine.learner.best(),
        learnt=engine.learner.learnt(),
    )

"""A protocol is data: its parameters per personality, its scripts and its reward."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.adaptation.errors import AdaptationError
from app.adaptation.space import Behaviour, OrdinalParameter, Space

PERSONALITIES = ("extrovert", "introvert")
# exercise-rate: Tapus 2008's exercises per window; pose: Mitsunaga 2008's movement and gaze
# from motion capture (app/adaptation/pose.py).
REWARDS = ("exercise-rate", "pose")
ALL_LEVELS = "*"


@dataclass(frozen=True)
class Protocol:
    """What the robot may vary for a patient, where it starts, what it says, how it is scored.

    ``spaces`` holds one parameter space per personality (Tapus 2008 gives extroverts and
    introverts different styles, distances and speeds). ``scripts[personality]`` maps a
    level label of ``script_parameter`` to the robot's lines; with no script parameter the
    single key ``"*"`` holds the lines for every behaviour.
    """

    name: str
    title: str
    citation: str
    spaces: dict[str, Space]
    scripts: dict[str, dict[str, tuple[str, ...]]]
    script_parameter: str | None = None
    reward: str = "exercise-rate"
    window_seconds: float = 30.0
    session_minutes: float = 15.0
    # A session's gate and learner options unless its settings say otherwise.
    gate: str = "auto"
    learner_defaults: dict[str, dict[str, Any]] = field(default_factory=dict)
    # What the robot performs in window k of a session seeded s, for protocols with a
    # repertoire of interaction behaviours (Mitsunaga 2008, Fig. 3(b)); None: the script.
    schedule: Callable[[int, int], dict[str, Any]] | None = None

    def __post_init__(self) -> None:
        if set(self.spaces) != set(PERSONALITIES):
            raise AdaptationError(
                f"protocol {self.name!r} needs a parameter space for each of {PERSONALITIES}"
            )
        if self.reward not in REWARDS:
            raise AdaptationError(f"protocol {self.name!r}: unknown reward {self.reward!r}")
        for personality, space in self.spaces.items():
            scripts = self.scripts.get(personality, {})
            if self.script_parameter is None:
                keys = {ALL_LEVELS}
            else:
                parameter = space[self.script_parameter]
                if not isinstance(parameter, OrdinalParameter):
                    raise AdaptationError(
                        f"protocol {self.name!r}: script parameter must be ordinal"
                    )
                keys = set(parameter.labels)
            missing = keys - set(scripts)
            if missing:
                raise AdaptationError(
                    f"protocol {self.name!r} ({personality}) has no script for {sorted(missing)}"
                )
            if any(not lines for lines in scripts.values()):
                raise AdaptationError(f"protocol {self.name!r} has an empty script")

    def space(self, personality: str) -> Space:
        if personality not in self.spaces:
            raise AdaptationError(
                f"personality must be one of {', '.join(PERSONALITIES)}, not {personality!r}"
            )
        return self.spaces[personality]

    def script_lines(self, personality: str, behaviour: Behaviour) -> tuple[str, ...]:
        """The lines the robot says while performing ``behaviour``."""
        space = self.space(personality)
        if self.script_parameter is None:
            return self.scripts[personality][ALL_LEVELS]
        level = int(behaviour[space.index(self.script_parameter)])
        label = space[self.script_parameter].labels[level - 1]  # type: ignore[union-attr]
        return self.scripts[personality][label]

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "title": self.title,
            "citation": self.citation,
            "reward": self.reward,
            "script_parameter": self.script_parameter,
            "window_seconds": self.window_seconds,
            "session_minutes": self.session_minutes,
            "gate": self.gate,
            "learner_defaults": self.learner_defaults,
            "spaces": {k: s.to_json() for k, s in self.spaces.items()},
            "scripts": {k: {lk: list(v) for lk, v in s.items()} for k, s in self.scripts.items()},
        }

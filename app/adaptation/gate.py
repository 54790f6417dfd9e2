"""Tapus's gate: adapt only while the patient performs below a threshold."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from app.adaptation.errors import AdaptationError

GATE_MODES = ("off", "fixed", "auto")


@dataclass
class Gate:
    """Decides after every window whether the next one explores or holds.

    Tapus 2008 (Sec. IV-B): adaptation "was automatically activated only when the
    participant was performing below the set threshold". Rates here are fatigue-compensated
    exercises per minute, averaged over the last two windows so that one lucky or unlucky
    window does not flip the gate.

    - ``off``: always adapt.
    - ``fixed``: the threshold is set for the session (exercises per minute).
    - ``auto``: the threshold is ``fraction`` of the patient's own best two-window rate so
      far, after ``warmup`` windows of adaptation.
    """

    mode: str = "auto"
    threshold: float | None = None
    fraction: float = 0.9
    warmup: int = 4
    recent: list[float] = field(default_factory=list)
    best: float = 0.0
    windows: int = 0
    adapting: bool = True

    def __post_init__(self) -> None:
        if self.mode not in GATE_MODES:
            raise AdaptationError(
                f"gate mode must be one of {', '.join(GATE_MODES)}, not {self.mode!r}"
            )
        if self.mode == "fixed":
            if self.threshold is None or isinstance(self.threshold, bool) or not self.threshold > 0:
                raise AdaptationError("a fixed gate needs a threshold > 0 exercises per minute")
            self.threshold = float(self.threshold)
        if not 0 < self.fraction <= 1:
            raise AdaptationError(f"gate fraction must be in (0, 1], not {self.fraction!r}")

    def current_threshold(self) -> float | None:
        if self.mode == "fixed":
            return self.threshold
        if self.mode == "auto" and self.windows >= self.warmup:
            return self.fraction * self.best
        return None

    def observe(self, adjusted_rate: float) -> bool:
        """Take a window's compensated rate; return whether the next window adapts."""
        self.recent = [*self.recent[-1:], float(adjusted_rate)]
        smoothed = sum(self.recent) / len(self.recent)
        self.windows += 1
        self.best = max(self.best, smoothed)
        threshold = self.current_threshold()
        self.adapting = threshold is None or smoothed < threshold
        return self.adapting

    def explain(self) -> str:
        threshold = self.current_threshold()
        if self.mode == "off":
            return "adapting: the gate is off"
        if threshold is None:
            return "adapting: learning the patient's own best rate first"
        smoothed = sum(self.recent) / len(self.recent) if self.recent else 0.0
        if self.adapting:
            return f"adapting: {smoothed:.1f} exercises/min is below the threshold {threshold:.1f}"
        return (
            f"holding the current behaviour: {smoothed:.1f} exercises/min is at or above "
            f"the threshold {threshold:.1f}"
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "threshold": self.threshold,
            "fraction": self.fraction,
            "warmup": self.warmup,
            "recent": list(self.recent),
            "best": self.best,
            "windows": self.windows,
            "adapting": self.adapting,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Gate:
        return cls(**data)

"""Tapus's gate: adapt only while the patient performs below a threshold."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from app.adaptation.errors import AdaptationError

GATE_MODES = ("off", "fixed", "auto")
# The fatigue allowance is bounded: a fitted decay steeper than this is not believed (the
# fit mixes fatigue with the learner's own progress), and the threshold is never lowered
# by more than this share.
MAX_FATIGUE_PER_MIN = 0.05
MAX_ALLOWANCE = 0.25


@dataclass
class FatigueTrend:
    """An online least-squares fit of log(counted rate) against session minutes.

    Tapus 2008 (Sec. III) notes that patients slow down as they tire whatever the robot
    does; the fitted decay is kept in [-MAX_FATIGUE_PER_MIN, 0] (fatigue only slows) and is
    flat until ``min_windows`` windows have closed. An empty window counts as half an
    exercise, so that its log is finite.
    """

    min_windows: int = 4
    n: float = 0.0
    sum_t: float = 0.0
    sum_y: float = 0.0
    sum_tt: float = 0.0
    sum_ty: float = 0.0

    def observe(self, minute: float, rate: float, minutes: float) -> None:
        y = math.log(max(rate, 0.5 / minutes))
        self.n += 1
        self.sum_t += minute
        self.sum_y += y
        self.sum_tt += minute * minute
        self.sum_ty += minute * y

    @property
    def slope(self) -> float:
        """Fitted change of log(rate) per minute, in [-MAX_FATIGUE_PER_MIN, 0]."""
        if self.n < self.min_windows:
            return 0.0
        spread = self.n * self.sum_tt - self.sum_t**2
        if spread <= 1e-12:
            return 0.0
        fitted = (self.n * self.sum_ty - self.sum_t * self.sum_y) / spread
        return min(0.0, max(-MAX_FATIGUE_PER_MIN, fitted))


@dataclass
class Gate:
    """Decides after every window whether the next one explores or holds.

    Tapus 2008 (Sec. IV-B): adaptation "was automatically activated only when the
    participant was performing below the set threshold". Rates here are counted exercises
    per minute, averaged over the last two windows so that one lucky or unlucky window does
    not flip the gate. As in Tapus (Sec. III, "we adjusted the threshold value to reduce the
    effects of fatigue"), the threshold is lowered by the fitted fatigue since the rate it
    refers to (the best one, or the session's start), by at most MAX_ALLOWANCE.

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
    best_minute: float = 0.0
    minute: float = 0.0
    trend: FatigueTrend = field(default_factory=FatigueTrend)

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
        if isinstance(self.trend, dict):
            self.trend = FatigueTrend(**self.trend)

    def allowance(self) -> float:
        """The share the threshold is lowered by for fatigue, in [0, MAX_ALLOWANCE]."""
        since = self.minute - (self.best_minute if self.mode == "auto" else 0.0)
        return min(MAX_ALLOWANCE, -math.expm1(self.trend.slope * max(since, 0.0)))

    def current_threshold(self) -> float | None:
        if self.mode == "fixed":
            assert self.threshold is not None
            return self.threshold * (1.0 - self.allowance())
        if self.mode == "auto" and self.windows >= self.warmup:
            return self.fraction * self.best * (1.0 - self.allowance())
        return None

    def observe(self, rate: float, start: float, end: float) -> bool:
        """Take a window's counted rate and span (seconds); return whether the next adapts."""
        self.recent = [*self.recent[-1:], float(rate)]
        smoothed = sum(self.recent) / len(self.recent)
        self.windows += 1
        self.minute = (start + end) / 120.0
        self.trend.observe(self.minute, float(rate), (end - start) / 60.0)
        if smoothed > self.best:
            self.best, self.best_minute = smoothed, self.minute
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
        lowered = self.allowance()
        why = f" (lowered {lowered:.0%} for fatigue)" if lowered >= 0.005 else ""
        if self.adapting:
            return (
                f"adapting: {smoothed:.1f} exercises/min counted is below the threshold "
                f"{threshold:.1f}{why}"
            )
        return (
            f"holding the current behaviour: {smoothed:.1f} exercises/min counted is at or "
            f"above the threshold {threshold:.1f}{why}"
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
            "best_minute": self.best_minute,
            "minute": self.minute,
            "trend": dict(vars(self.trend)),  # its fields (asdict copies deeply: slow, per post)
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Gate:
        return cls(**data)

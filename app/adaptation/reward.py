"""From a window's exercise count to the reward the learner sees, corrected for fatigue."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from app.adaptation.errors import AdaptationError


@dataclass
class FatigueTrend:
    """An online least-squares fit of log(exercise rate) against session time.

    Tapus 2008 (Sec. III) notes that patients slow down as they tire whatever the robot
    does. We fit log(rate) = a + b * t over the windows so far and keep b <= 0 (fatigue only
    slows); the reward is the rate scaled back to the start of the session, rate * exp(-b t),
    so later windows are not blamed on the behaviour that happened to run then. Until
    ``min_windows`` windows have closed the trend is flat.
    """

    min_windows: int = 4
    n: float = 0.0
    sum_t: float = 0.0
    sum_y: float = 0.0
    sum_tt: float = 0.0
    sum_ty: float = 0.0

    def observe(self, minute: float, rate: float, minutes: float) -> None:
        # An empty window counts as half an exercise, so that its log is finite.
        y = math.log(max(rate, 0.5 / minutes))
        self.n += 1
        self.sum_t += minute
        self.sum_y += y
        self.sum_tt += minute * minute
        self.sum_ty += minute * y

    @property
    def slope(self) -> float:
        """Fitted change of log(rate) per minute, never positive."""
        if self.n < self.min_windows:
            return 0.0
        spread = self.n * self.sum_tt - self.sum_t**2
        if spread <= 1e-12:
            return 0.0
        return min(0.0, (self.n * self.sum_ty - self.sum_t * self.sum_y) / spread)

    def compensation(self, minute: float) -> float:
        return math.exp(-self.slope * minute)

    def to_json(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, float]) -> FatigueTrend:
        return cls(**data)


@dataclass
class ExerciseRateReward:
    """Tapus 2008's reward: exercises counted in the window, with fatigue compensated.

    ``rate`` is exercises per minute; ``reward`` is the compensated rate times the nominal
    window length, i.e. the exercises a full window would have held with no fatigue.
    """

    window_seconds: float
    fatigue_compensation: bool = True
    trend: FatigueTrend | None = None

    def __post_init__(self) -> None:
        if self.trend is None:
            self.trend = FatigueTrend()

    def evaluate(self, *, exercises: int, start: float, end: float) -> tuple[float, float, float]:
        """Return (rate per minute, compensated rate per minute, reward) for one window."""
        if isinstance(exercises, bool) or not isinstance(exercises, int) or exercises < 0:
            raise AdaptationError(f"exercises must be a whole number >= 0, not {exercises!r}")
        if not end > start:
            raise AdaptationError(f"a window must end after it starts ({start} .. {end})")
        minutes = (end - start) / 60.0
        rate = exercises / minutes
        middle = (start + end) / 120.0
        assert self.trend is not None
        if self.fatigue_compensation:
            self.trend.observe(middle, rate, minutes)
            adjusted = rate * self.trend.compensation(middle)
        else:
            adjusted = rate
        return rate, adjusted, adjusted * self.window_seconds / 60.0

    def to_json(self) -> dict:
        assert self.trend is not None
        return {
            "window_seconds": self.window_seconds,
            "fatigue_compensation": self.fatigue_compensation,
            "trend": self.trend.to_json(),
        }

    @classmethod
    def from_json(cls, data: dict) -> ExerciseRateReward:
        return cls(
            window_seconds=data["window_seconds"],
            fatigue_compensation=data["fatigue_compensation"],
            trend=FatigueTrend.from_json(data["trend"]),
        )

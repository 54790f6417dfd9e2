"""From a window's exercise count to the reward the learner sees: what was counted."""

from __future__ import annotations

from dataclasses import dataclass

from app.adaptation.errors import AdaptationError


@dataclass
class ExerciseRateReward:
    """Tapus 2008's reward: the exercises counted in the window, per nominal window.

    ``rate`` is exercises per minute as counted; ``reward`` is that rate times the nominal
    window length, i.e. the count itself for a full window. Nothing is compensated here:
    fatigue is weighed where it can be (the Thompson learner models it; the gate lowers
    its threshold by a bounded allowance), so a reward never claims more than was counted.
    A window cut short is never told to a learner under half its length, so the reward of
    a told window is at most twice its count.
    """

    window_seconds: float

    def evaluate(self, *, exercises: int, start: float, end: float) -> tuple[float, float]:
        """Return (counted rate per minute, reward) for one window."""
        if isinstance(exercises, bool) or not isinstance(exercises, int) or exercises < 0:
            raise AdaptationError(f"exercises must be a whole number >= 0, not {exercises!r}")
        if not end > start:
            raise AdaptationError(f"a window must end after it starts ({start} .. {end})")
        rate = exercises / ((end - start) / 60.0)
        return rate, rate * self.window_seconds / 60.0

    def to_json(self) -> dict:
        return {"window_seconds": self.window_seconds}

    @classmethod
    def from_json(cls, data: dict) -> ExerciseRateReward:
        # Snapshots from before issue 10 also hold a fatigue trend: it is no longer used.
        return cls(window_seconds=data["window_seconds"])

"""The acceptable intervals a patient states in the survey (Mitsunaga 2008, Sec. III-C-4)."""

from __future__ import annotations

from app.adaptation.space import Space
from app.errors import Invalid


def survey_intervals(space: Space, given: dict[str, tuple[float, float]]) -> dict[str, list]:
    """Each [closest, farthest] checked against its parameter's bounds, in order."""
    intervals = {}
    for name, (low, high) in given.items():
        parameter = space[name]
        low, high = parameter.check(low), parameter.check(high)
        if low > high:
            raise Invalid(f"acceptable.{name}: {low} is above {high}; give [lowest, highest]")
        intervals[name] = [low, high]
    return intervals

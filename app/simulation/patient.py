"""A simulated patient: how many exercises they do under a given robot behaviour.

The model (docs/simulation.md has it with its defaults):

    rate(t) = r0 * prod_i (1 - s_i) ** d_i * exp(-f * t / 60) * (1 - q * [t - c < D])

where r0 is the fresh exercise rate at the preferred behaviour (per minute), d_i the
distance of parameter i from the preferred value in steps (levels, or epsilons for a
continuous parameter), s_i the share of the rate lost per step, f the fatigue per minute,
c the time of the last behaviour change and q the drop for D seconds after it
(distraction). A window's count is Poisson with mean the integral of the rate over the
window, times a Gamma(1/k, k) factor when over-dispersion k > 0.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.space import Behaviour, Space

EXTROVERSION_THRESHOLD = 12  # EPI extraversion scale 0-24; E >= 12 counts as extrovert


def personality_of(extraversion: float) -> str:
    return "extrovert" if extraversion >= EXTROVERSION_THRESHOLD else "introvert"


@dataclass(frozen=True)
class SimulatedPatient:
    extraversion: float
    preferred: dict[str, float]
    sensitivity: dict[str, float]
    rate: float
    fatigue: float
    distraction_drop: float
    distraction_seconds: float
    overdispersion: float
    pencil_grams: float

    @property
    def personality(self) -> str:
        return personality_of(self.extraversion)

    def preference(self, space: Space) -> Behaviour:
        """The patient's preferred behaviour in ``space``."""
        missing = [n for n in space.names if n not in self.preferred]
        if missing:
            raise AdaptationError(f"the simulated patient has no preferred {', '.join(missing)}")
        return space.check({n: self.preferred[n] for n in space.names})

    def match(self, space: Space, behaviour: Behaviour) -> float:
        """The share of the preferred-behaviour rate the patient keeps under ``behaviour``."""
        factor = 1.0
        for p, value in zip(space.parameters, behaviour, strict=True):
            steps = p.steps_between(value, self.preferred[p.name])
            factor *= (1.0 - self.sensitivity.get(p.name, 0.0)) ** steps
        return factor

    def expected(
        self, space: Space, behaviour: Behaviour, start: float, end: float, changed_at: float
    ) -> float:
        """Expected exercises between ``start`` and ``end`` seconds (integral of rate(t))."""
        per_second = self.rate / 60.0 * self.match(space, behaviour)
        total = _fatigue_integral(self.fatigue, start, end)
        distracted_end = min(end, changed_at + self.distraction_seconds)
        if distracted_end > start:
            total -= self.distraction_drop * _fatigue_integral(
                self.fatigue, max(start, changed_at), distracted_end
            )
        return per_second * total

    def exercises(
        self,
        space: Space,
        behaviour: Behaviour,
        start: float,
        end: float,
        changed_at: float,
        rng: np.random.Generator,
    ) -> int:
        """A random count of exercises done between ``start`` and ``end``."""
        mean = self.expected(space, behaviour, start, end, changed_at)
        if self.overdispersion > 0:
            mean *= rng.gamma(1.0 / self.overdispersion, self.overdispersion)
        return int(rng.poisson(mean))

    def exercise_times(
        self,
        space: Space,
        behaviour: Behaviour,
        start: float,
        end: float,
        changed_at: float,
        rng: np.random.Generator,
    ) -> list[float]:
        """When the exercises between ``start`` and ``end`` are done, in order (seconds).

        The count is ``exercises()``'s; given the count, the times of a Poisson process with
        rate(t) are independent draws from the density rate(t) / ∫ rate, found here by
        inverting the expected count ``expected(start, t)`` (the Gamma factor scales the
        rate evenly, so it leaves the times' density alone).
        """
        count = self.exercises(space, behaviour, start, end, changed_at, rng)
        if count == 0:
            return []
        total = self.expected(space, behaviour, start, end, changed_at)
        times = []
        for share in np.sort(rng.uniform(0.0, 1.0, size=count)):
            target = float(share) * total
            low, high = start, end
            for _ in range(48):  # bisection: the expected count grows with t
                middle = (low + high) / 2
                if self.expected(space, behaviour, start, middle, changed_at) < target:
                    low = middle
                else:
                    high = middle
            times.append((low + high) / 2)
        return times

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "personality": self.personality}


def _fatigue_integral(fatigue: float, start: float, end: float) -> float:
    """Integral of exp(-fatigue * t / 60) dt over [start, end] seconds."""
    if end <= start:
        return 0.0
    if fatigue == 0:
        return end - start
    k = fatigue / 60.0
    return (math.exp(-k * start) - math.exp(-k * end)) / k

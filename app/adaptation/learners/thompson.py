"""Thompson sampling on a Gamma-Poisson model of exercise counts, a preference per parameter."""

from __future__ import annotations

import string
from types import MappingProxyType
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Learner
from app.adaptation.space import Behaviour, OrdinalParameter, Space

# Weak Gamma(shape, rate) prior on the patient's count per window at their preferred
# behaviour: mean 100, so any real rate dominates it after one window.
BASE_SHAPE = 1.0
BASE_RATE = 0.01
# How much of the rate a patient may lose per level away from their preference: from "does
# not care" to "strongly minds". The simulated cohorts lie in 0.03-0.35 (docs/simulation.md).
SENSITIVITIES = (0.0, 0.05, 0.1, 0.2, 0.3, 0.45, 0.6)


class Thompson(Learner):
    """Model: count ~ Poisson(base * prod_i (1 - s_i) ** d_i(level_i, p_i)).

    Each parameter i has an unknown preferred level p_i and sensitivity s_i; d_i counts the
    steps between the level run and p_i (0 or 1 for unordered levels such as voices). The
    structure is additive in log-rate, so a window informs every parameter at once. The
    base rate has a Gamma prior and is integrated out (Gamma-Poisson conjugacy), leaving an
    exact posterior over the finite grid of (p_i, s_i) hypotheses. Each window the learner
    draws one hypothesis from that posterior and runs its preferred behaviour (Thompson
    sampling); a parameter the draw says the patient does not mind (s_i = 0) stays where it
    is, sparing the patient the distraction of a change. With ``gentle`` each parameter
    moves at most one level per window.
    """

    name = "thompson"
    summary_line = "Thompson sampling, Gamma-Poisson model of counts, a preference per parameter"
    # temper 2: after n windows the posterior is raised to the power 1 + n/2 before the draw;
    # on every built-in cohort this beat plain Thompson sampling (temper 0) by 0.01-0.05 of
    # the oracle's exercises in 15-minute sessions (docs/adaptation.md).
    option_defaults = MappingProxyType({"gentle": False, "temper": 2.0})

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        if not space.ordinal:
            raise AdaptationError(
                "learner 'thompson' needs ordinal parameters; use 'pgrl' for continuous ones"
            )
        if not isinstance(self.options["gentle"], bool):
            raise AdaptationError(
                f"thompson: gentle must be true or false, not {self.options['gentle']!r}"
            )
        temper = self.options["temper"]
        if isinstance(temper, bool) or not isinstance(temper, int | float) or temper < 0:
            raise AdaptationError(f"thompson: temper must be a number >= 0, not {temper!r}")
        self.parameters: list[OrdinalParameter] = list(space.parameters)  # type: ignore[arg-type]
        # Per parameter: hypotheses (peak, sensitivity), log factor table [hypothesis, level].
        self.peaks: list[np.ndarray] = []
        self.sensitivity: list[np.ndarray] = []
        self.log_factor: list[np.ndarray] = []
        for p in self.parameters:
            peak, s = np.meshgrid(np.arange(1, p.size + 1), SENSITIVITIES, indexing="ij")
            peak, s = peak.ravel(), s.ravel()
            levels = np.arange(1, p.size + 1)
            steps = np.abs(levels[None, :] - peak[:, None]).astype(float)
            if not p.ordered:
                steps = (steps > 0).astype(float)
            self.peaks.append(peak)
            self.sensitivity.append(s)
            self.log_factor.append(steps * np.log1p(-s)[:, None])
        self.shape = tuple(len(h) for h in self.peaks)
        self.levels: list[list[int]] = []
        self.rewards: list[float] = []
        self.current: Behaviour = self.start
        self.posterior = np.full(self.shape, 1.0 / np.prod(self.shape))

    def _update_posterior(self) -> None:
        """Exact posterior over the hypothesis grid, base rate integrated out."""
        y = np.array(self.rewards)
        levels = np.array(self.levels, dtype=int).reshape(-1, len(self.parameters)) - 1
        n = len(self.parameters)
        log_post = np.zeros(self.shape)
        factors = []
        for i, table in enumerate(self.log_factor):
            column = table[:, levels[:, i]]  # [hypothesis, window]
            shape = [1] * n
            shape[i] = -1
            log_post = log_post + (column @ y).reshape(shape)
            factors.append(np.exp(column))
        letters = string.ascii_letters[:n]
        exposure = np.einsum(",".join(f"{c}z" for c in letters) + "->" + letters, *factors)
        log_post -= (BASE_SHAPE + y.sum()) * np.log(BASE_RATE + exposure)
        log_post -= log_post.max()
        posterior = np.exp(log_post)
        self.posterior = posterior / posterior.sum()

    def _marginal_peaks(self) -> list[np.ndarray]:
        """Per parameter, the posterior probability that each level is the preferred one."""
        result = []
        for i, p in enumerate(self.parameters):
            axes = tuple(j for j in range(len(self.parameters)) if j != i)
            by_hypothesis = self.posterior.sum(axis=axes)
            result.append(np.bincount(self.peaks[i] - 1, weights=by_hypothesis, minlength=p.size))
        return result

    def _toward(self, i: int, target: int) -> int:
        here = int(self.current[i])
        if not self.options["gentle"]:
            return target
        return here + int(np.sign(target - here))

    def _sampling_distribution(self) -> np.ndarray:
        """The posterior, sharpened as windows accumulate (plain posterior with temper 0)."""
        flat = self.posterior.ravel()
        temper = self.options["temper"]
        if not temper:
            return flat
        # A session is short: the later the window, the less a new exploration can still
        # pay back, so the draw leans towards the most probable hypothesis.
        power = 1.0 + len(self.rewards) / temper
        log_p = np.log(np.maximum(flat, np.finfo(float).tiny)) * power
        sharpened = np.exp(log_p - log_p.max())
        return sharpened / sharpened.sum()

    def _choose(self) -> Behaviour:
        if not self.rewards:
            # Nothing known yet: begin where the protocol says is acceptable for everyone
            # (Tapus 2008, Table I), not at a random corner of the space.
            return self.current
        flat = self._sampling_distribution()
        drawn = np.unravel_index(int(self.rng.choice(flat.size, p=flat)), self.shape)
        behaviour = []
        for i, h in enumerate(drawn):
            if self.sensitivity[i][h] == 0.0:
                behaviour.append(int(self.current[i]))
            else:
                behaviour.append(self._toward(i, int(self.peaks[i][h])))
        self.current = tuple(behaviour)
        return self.current

    def observe(self, behaviour: Behaviour, reward: float) -> None:
        """A held window is evidence like any other for this model."""
        self.levels.append([int(v) for v in self.space.check(behaviour)])
        self.rewards.append(max(float(reward), 0.0))
        self._update_posterior()

    def _learn(self, behaviour: Behaviour, reward: float) -> dict[str, Any]:
        self.observe(behaviour, reward)
        return {
            "window": self.windows_told,
            "behaviour": list(behaviour),
            "reward": reward,
            "preference": self._preference(),
        }

    def _preference(self) -> dict[str, list[float]]:
        return {
            p.name: m.tolist() for p, m in zip(self.parameters, self._marginal_peaks(), strict=True)
        }

    def best(self) -> Behaviour:
        """Per parameter, the most probable preferred level (the current one on a tie)."""
        chosen = []
        for i, marginal in enumerate(self._marginal_peaks()):
            here = int(self.current[i])
            top = max(range(1, len(marginal) + 1), key=lambda lv: (marginal[lv - 1], lv == here))
            chosen.append(self._toward(i, top))
        return tuple(chosen)

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "preference": self._preference()}

    def _state(self) -> dict[str, Any]:
        return {
            "levels": [list(row) for row in self.levels],
            "rewards": list(self.rewards),
            "current": list(self.current),
        }

    def _restore(self, state: dict[str, Any]) -> None:
        self.levels = [[int(v) for v in row] for row in state["levels"]]
        self.rewards = [float(r) for r in state["rewards"]]
        self.current = self.space.check(state["current"])
        if self.rewards:
            self._update_posterior()

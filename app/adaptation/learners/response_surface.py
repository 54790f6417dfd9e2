"""A quadratic reward surface over every window, behaviours as offsets: step toward its top."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Counted, Learner
from app.adaptation.learners.behaviour_baseline import behaviour_run, moved
from app.adaptation.space import Behaviour, Space

# The first noise guess (reward units): Mitsunaga's R spreads by about 50 within a behaviour.
FIRST_NOISE = 50.0


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise AdaptationError(f"response-surface: {name} must be a positive number, not {value!r}")
    return float(value)


def fit_surface(
    keys: np.ndarray,
    active: np.ndarray,
    values: np.ndarray,
    rewards: np.ndarray,
    weights: np.ndarray,
    centre: np.ndarray,
    *,
    behaviours: int,
    noise: float,
    slope_sd: float,
    curvature_mean: float,
    curvature_sd: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Posterior mean and covariance of the surface's coefficients, and each window's residual.

    With values in epsilon units, ``centre`` the policy c, per window

        reward = mu[behaviour] + sum over the parameters j it used of
                 g_j (x_j - c_j) + h_j (x_j - c_j)^2 / 2 + noise

    coefficients ordered mu (one per behaviour: the behaviours' differences, a nuisance
    term), g (each parameter's slope at the policy), h (its curvature). Priors: mu flat,
    g ~ N(0, slope_sd^2), h ~ N(curvature_mean, curvature_sd^2) (the surface has a top).
    Ridge regression weighted by ``weights`` (recency).
    """
    n = len(centre)
    off = (values - centre) * active
    x = np.zeros((len(rewards), behaviours + 2 * n))
    x[np.arange(len(rewards)), keys] = 1.0
    x[:, behaviours : behaviours + n] = off
    x[:, behaviours + n :] = off**2 / 2
    prior_mean = np.concatenate(
        [np.full(behaviours, float(np.mean(rewards))), np.zeros(n), np.full(n, curvature_mean)]
    )
    prior_precision = np.concatenate(
        [
            np.full(behaviours, 1.0 / (10 * noise) ** 2),
            np.full(n, 1.0 / slope_sd**2),
            np.full(n, 1.0 / curvature_sd**2),
        ]
    )
    w = weights / noise**2
    precision = x.T @ (x * w[:, None]) + np.diag(prior_precision)
    covariance = np.linalg.inv(precision)
    mean = covariance @ (x.T @ (w * rewards) + prior_precision * prior_mean)
    return mean, covariance, rewards - x @ mean


class ResponseSurface(Learner):
    """A Bayesian quadratic surface of the rewards over recent windows, climbed per parameter.

    Mitsunaga 2008's rewards differ by behaviour more than by parameters, a behaviour uses
    only its own distance (Fig. 3(b)), and the hug's distance is used in one window in ten.
    PGRL and ``pgrl-baseline`` judge a parameter on its last few trials and forget them
    after a step. Here every window stays evidence: after each, one weighted ridge
    regression (``fit_surface``: an offset per behaviour, a slope and a curvature per
    parameter around the policy; a window's weight halves every ``half_life`` windows).
    Each parameter the window used then moves toward the surface's top, -g/h epsilon, at
    most its trust radius (which grows x1.2 while its steps agree, x0.7 when they turn),
    if its slope is ``confidence`` standard deviations from flat; else it drifts
    ``drift`` epsilon the way the slope leans (far from a preference the surface is flat,
    Sec. V, and only drifting finds the slope again). Trials probe every parameter by
    +-``probe`` epsilon.
    """

    name = "response-surface"
    # Its priors are in Mitsunaga's reward units: on tapus-exp1 it fell below `fixed`
    # (0.496 against 0.510, 100 patients, seed 7; docs/mitsunaga.md), so it is not offered there.
    supports = ("continuous",)
    summary_line = "a quadratic reward surface over recent windows, behaviours as offsets"
    # Chosen on seeds 7 and 11 of `attune bench adaptation --protocol mitsunaga-proxemics`
    # (docs/mitsunaga.md has the variants): a half-life of 20 windows (200 s) keeps the fit
    # local; a curvature prior of -30 per epsilon^2 (a wall of the participant's discomfort
    # is about 100 reward units over 2-3 epsilon) keeps the top near the evidence.
    option_defaults = MappingProxyType(
        {
            "probe": 1.0,
            "trust": 1.0,
            "trust_max": 3.0,
            "half_life": 20.0,
            "slope_sd": 30.0,
            "curvature_mean": -30.0,
            "curvature_sd": 10.0,
            "confidence": 0.5,
            "drift": 0.1,
            "memory": 180,
        }
    )

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        o = self.options
        for name in ("probe", "trust", "trust_max", "half_life", "slope_sd", "curvature_sd"):
            _positive(name, o[name])
        for name in ("confidence", "drift"):
            value = o[name]
            if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
                raise AdaptationError(
                    f"response-surface: {name} must be a number >= 0, not {value!r}"
                )
        memory = o["memory"]
        if isinstance(memory, bool) or not isinstance(memory, int) or memory < 2:
            raise AdaptationError(
                f"response-surface: memory must be a whole number >= 2, not {memory!r}"
            )
        mean = o["curvature_mean"]
        if isinstance(mean, bool) or not isinstance(mean, int | float) or mean >= 0:
            raise AdaptationError(
                f"response-surface: curvature_mean must be negative (a top), not {mean!r}"
            )
        self.epsilon = np.array([float(p.step) for p in space.parameters])
        self.policy = np.array([float(v) for v in self.start])
        self.trust = [float(o["trust"])] * len(space)
        self.last_sign = [0] * len(space)
        self.noise = FIRST_NOISE
        # The behaviours seen, in order, each with the parameters it uses (0/1 per parameter;
        # a behaviour's are fixed by the protocol, Fig. 3(b), so its first window gives them).
        self.behaviours: list[str] = []
        self.masks: list[list[float]] = []
        # The last `memory` windows: [behaviour index, values tried (epsilon units)..., reward].
        self.windows: list[list[float]] = []
        self.steps = 0

    def _choose(self) -> Behaviour:
        """Each parameter probed by +-probe epsilon, at random."""
        signs = self.rng.choice([-1.0, 1.0], size=len(self.space))
        return moved(self.space, self.policy, signs * self.options["probe"] * self.epsilon)

    def _learn(
        self, behaviour: Behaviour, reward: float, counted: Counted | None
    ) -> dict[str, Any] | None:
        key, used = behaviour_run(self.space, counted)
        if key not in self.behaviours:
            mask = [1.0 if j in used else 0.0 for j in range(len(self.space))]
            self.behaviours.append(key)
            self.masks.append(mask)
        index = self.behaviours.index(key)
        values = (np.array(behaviour, dtype=float) / self.epsilon).tolist()
        self.windows.append([float(index), *values, reward])
        del self.windows[: -self.options["memory"]]
        return self._climb(np.array(self.masks[index]))

    def _climb(self, mask: np.ndarray) -> dict[str, Any] | None:
        """Fit the surface; move each parameter the window used toward its top."""
        o = self.options
        n = len(self.space)
        rows = np.array(self.windows)
        keys = rows[:, 0].astype(int)
        ages = np.arange(len(rows))[::-1]
        mean, covariance, residuals = fit_surface(
            keys,
            np.array(self.masks)[keys],
            rows[:, 1 : 1 + n],
            rows[:, -1],
            0.5 ** (ages / o["half_life"]),
            self.policy / self.epsilon,
            behaviours=len(self.behaviours),
            noise=self.noise,
            slope_sd=o["slope_sd"],
            curvature_mean=o["curvature_mean"],
            curvature_sd=o["curvature_sd"],
        )
        k = len(self.behaviours)
        if len(rows) > k + 2 * n:
            # The next fit's noise: this one's residuals (floored: a perfect fit is luck).
            self.noise = float(max(5.0, np.sqrt(np.mean(residuals**2))))
        stepped = {}
        for j in np.flatnonzero(mask):
            slope, curvature = float(mean[k + j]), float(mean[k + n + j])
            slope_sd = float(np.sqrt(covariance[k + j, k + j]))
            trust = self.trust[j]
            if abs(slope) < o["confidence"] * slope_sd:
                # Flat here, as far as the windows tell: drift the way it leans.
                move = float(np.sign(slope)) * o["drift"]
            else:
                move = -slope / curvature if curvature < 0 else float(np.sign(slope)) * trust
                move = float(np.clip(move, -trust, trust))
            parameter = self.space.parameters[j]
            before = float(self.policy[j])
            self.policy[j] = parameter.clip(before + move * self.epsilon[j])
            sign = int(np.sign(self.policy[j] - before))
            if sign:
                grow = 1.2 if sign == self.last_sign[j] else 0.7
                self.trust[j] = float(np.clip(trust * grow, 0.1, o["trust_max"]))
                self.last_sign[j] = sign
                stepped[parameter.name] = {
                    "slope": slope,
                    "slope_sd": slope_sd,
                    "curvature": curvature,
                    "before": before,
                    "after": float(self.policy[j]),
                }
        if not stepped:
            return None
        self.steps += 1
        return {"iteration": self.steps, "stepped": stepped, "behaviour_after": list(self.best())}

    def best(self) -> Behaviour:
        return self.space.realise(self.policy)

    def summary(self) -> dict[str, Any]:
        return {
            **super().summary(),
            "iteration": self.steps,
            "policy": self.policy.tolist(),
            "trust": list(self.trust),
            "noise": self.noise,
        }

    def _state(self) -> dict[str, Any]:
        return {
            "policy": self.policy.tolist(),
            "trust": list(self.trust),
            "last_sign": list(self.last_sign),
            "noise": self.noise,
            "behaviours": list(self.behaviours),
            "masks": [list(m) for m in self.masks],
            "windows": [list(r) for r in self.windows],
            "steps": self.steps,
        }

    def _restore(self, state: dict[str, Any]) -> None:
        self.policy = np.array(state["policy"], dtype=float)
        self.trust = [float(t) for t in state["trust"]]
        self.last_sign = [int(s) for s in state["last_sign"]]
        self.noise = float(state["noise"])
        self.behaviours = [str(b) for b in state["behaviours"]]
        self.masks = [[float(x) for x in m] for m in state["masks"]]
        self.windows = [[float(x) for x in r] for r in state["windows"]]
        self.steps = int(state["steps"])

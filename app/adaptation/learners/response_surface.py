"""A quadratic response surface over every window, behaviours as offsets: step to its top."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Counted, Learner
from app.adaptation.space import Behaviour, Space

# Windows without a scheduled behaviour (a protocol with no schedule) share one offset and
# use every parameter.
EVERY_BEHAVIOUR = "*"


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise AdaptationError(f"response-surface: {name} must be a positive number, not {value!r}")
    return float(value)


def fit_surface(
    keys: list[int],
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
    """Posterior mean and covariance of the surface, and each window's residual.

    The model (values in epsilon units, ``centre`` the policy):

        reward = mu[behaviour] + sum over the parameters the behaviour used of
                 g_j (x_j - c_j) + h_j (x_j - c_j)^2 / 2

    coefficients ordered mu (one per behaviour), then g, then h. The offsets mu take the
    behaviours' differences off (a nuisance term); g is each parameter's slope at the
    policy and h its curvature, with a prior that the surface has a top (h < 0).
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
    """A Bayesian quadratic surface of the rewards over every window, stepped up per parameter.

    Mitsunaga 2008's rewards differ by behaviour more than by parameters, and a behaviour
    uses only its own distance (Fig. 3(b)); the hug's distance is used in one window in
    ten. PGRL and ``pgrl-baseline`` judge a parameter on the last few trials and forget
    them after a step. Here every window stays evidence: one least-squares surface, a
    reward offset per behaviour plus a quadratic per parameter around the policy, weighted
    towards recent windows, fitted after each window. A parameter moves toward the
    surface's top (-g/h) once its slope is ``confidence`` standard deviations from flat, at
    most its trust radius, which grows while its steps agree and shrinks when they turn.
    """

    name = "response-surface"
    summary_line = "a quadratic reward surface over every window, behaviours as offsets"
    option_defaults = MappingProxyType(
        {
            "probe": 1.0,
            "probe_max": 3.0,
            "probe_growth": 1.1,
            "trust": 1.0,
            "trust_max": 3.0,
            "half_life": 60.0,
            "slope_sd": 30.0,
            "curvature_mean": -10.0,
            "curvature_sd": 10.0,
            "confidence": 1.0,
            "drift": 0.0,
            "memory": 180,
        }
    )

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        o = self.options
        for name in (
            "probe",
            "probe_max",
            "probe_growth",
            "trust",
            "trust_max",
            "half_life",
            "slope_sd",
            "curvature_sd",
            "confidence",
        ):
            _positive(name, o[name])
        memory = o["memory"]
        if isinstance(memory, bool) or not isinstance(memory, int) or memory < 2:
            raise AdaptationError(
                f"response-surface: memory must be a whole number >= 2, not {memory!r}"
            )
        if not isinstance(o["curvature_mean"], int | float) or o["curvature_mean"] >= 0:
            raise AdaptationError("response-surface: curvature_mean must be negative (a top)")
        self.epsilon = np.array([float(p.step) for p in space.parameters])
        self.policy = np.array([float(v) for v in self.start])
        self.trust = [float(o["trust"])] * len(space)
        self.probes = [float(o["probe"])] * len(space)
        self.last_sign = [0] * len(space)
        self.noise = 50.0
        self.behaviours: list[str] = []
        # Every window: [behaviour index, active mask..., values (epsilon units)..., reward].
        self.windows: list[list[float]] = []
        self.steps = 0

    def _choose(self) -> Behaviour:
        """Each parameter probed by +-its probe size, at random."""
        signs = self.rng.choice([-1.0, 1.0], size=len(self.space))
        moved = [
            p.clip(x + s * probe * e)
            for p, x, e, s, probe in zip(
                self.space.parameters, self.policy, self.epsilon, signs, self.probes, strict=True
            )
        ]
        return self.space.realise(moved)

    def _learn(
        self, behaviour: Behaviour, reward: float, counted: Counted | None
    ) -> dict[str, Any] | None:
        context = counted.context if counted is not None else None
        key = str(context["key"]) if context and "key" in context else EVERY_BEHAVIOUR
        n = len(self.space)
        mask = np.zeros(n)
        if context and "active_parameters" in context:
            mask[[self.space.index(p) for p in context["active_parameters"]]] = 1.0
        else:
            mask[:] = 1.0
        if key not in self.behaviours:
            self.behaviours.append(key)
        values = np.array(behaviour, dtype=float) / self.epsilon
        self.windows.append([float(self.behaviours.index(key)), *mask, *values, reward])
        del self.windows[: -self.options["memory"]]
        return self._step(mask)

    def _step(self, mask: np.ndarray) -> dict[str, Any] | None:
        """Fit the surface; move each parameter the window used toward its top."""
        o = self.options
        n = len(self.space)
        rows = np.array(self.windows)
        ages = np.arange(len(rows))[::-1]
        centre = self.policy / self.epsilon
        mean, covariance, residuals = fit_surface(
            rows[:, 0].astype(int).tolist(),
            rows[:, 1 : 1 + n],
            rows[:, 1 + n : 1 + 2 * n],
            rows[:, -1],
            0.5 ** (ages / o["half_life"]),
            centre,
            behaviours=len(self.behaviours),
            noise=self.noise,
            slope_sd=o["slope_sd"],
            curvature_mean=o["curvature_mean"],
            curvature_sd=o["curvature_sd"],
        )
        if len(rows) > len(self.behaviours) + 2 * n:
            self.noise = float(max(5.0, np.sqrt(np.mean(residuals**2))))
        k = len(self.behaviours)
        stepped = {}
        for j in np.flatnonzero(mask):
            slope, curvature = float(mean[k + j]), float(mean[k + n + j])
            slope_sd = float(np.sqrt(covariance[k + j, k + j]))
            growth = o["probe_growth"]
            trust = self.trust[j]
            if abs(slope) < o["confidence"] * slope_sd:
                # Flat here, as far as the windows tell: look farther.
                self.probes[j] = min(o["probe_max"], self.probes[j] * growth)
                if not o["drift"]:
                    continue
                move = float(np.sign(slope)) * o["drift"]
            else:
                self.probes[j] = max(o["probe"], self.probes[j] / growth)
                move = -slope / curvature if curvature < 0 else np.sign(slope) * trust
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
            "probes": list(self.probes),
            "last_sign": list(self.last_sign),
            "noise": self.noise,
            "behaviours": list(self.behaviours),
            "windows": [list(r) for r in self.windows],
            "steps": self.steps,
        }

    def _restore(self, state: dict[str, Any]) -> None:
        self.policy = np.array(state["policy"], dtype=float)
        self.trust = [float(t) for t in state["trust"]]
        self.probes = [float(p) for p in state["probes"]]
        self.last_sign = [int(s) for s in state["last_sign"]]
        self.noise = float(state["noise"])
        self.behaviours = [str(b) for b in state["behaviours"]]
        self.windows = [[float(x) for x in r] for r in state["windows"]]
        self.steps = int(state["steps"])

"""Policy-gradient RL of Kohl & Stone, as in Tapus 2008 (Fig. 4) and Mitsunaga 2008 (Fig. 2)."""

from __future__ import annotations

from collections import Counter
from types import MappingProxyType
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Counted, Learner
from app.adaptation.space import Behaviour, Space


def sign_averages(
    signs: np.ndarray, rewards: np.ndarray
) -> list[tuple[float | None, float | None, float | None]]:
    """Per dimension, the mean reward of trials moved by +eps, 0 and -eps (None if none were)."""
    averages = []
    for column in signs.T:
        groups = []
        for sign in (1, 0, -1):
            chosen = rewards[column == sign]
            groups.append(float(chosen.mean()) if chosen.size else None)
        averages.append((groups[0], groups[1], groups[2]))
    return averages


def partial_derivative(plus: float | None, zero: float | None, minus: float | None) -> float:
    """One dimension of the gradient estimate (Tapus Fig. 4, steps 17-21).

    The gradient is 0 when the unperturbed trials did strictly better than every perturbed
    group that was tried; ties therefore count as "not best" and the perturbed groups are
    compared, exactly as the strict ``>`` in the paper. When one perturbed group is empty
    (few trials, or the +eps/-eps move was clipped at the end of the range) the unperturbed
    group stands in for it; with nothing to compare the gradient is 0.
    """
    tried = [a for a in (plus, minus) if a is not None]
    if not tried:
        return 0.0
    if zero is not None and all(zero > a for a in tried):
        return 0.0
    if plus is not None and minus is not None:
        return plus - minus
    if zero is None:
        return 0.0
    return plus - zero if plus is not None else zero - minus  # type: ignore[operator]


def normalised_step(gradient: np.ndarray, eta: float, epsilon: np.ndarray) -> np.ndarray:
    """Scale the gradient to length eta, then by each parameter's epsilon (Fig. 4, steps 23-26)."""
    norm = float(np.linalg.norm(gradient))
    if norm == 0.0:
        # No dimension showed a direction worth taking: stay put (no division by zero).
        return np.zeros_like(gradient)
    return gradient / norm * eta * epsilon


class PGRL(Learner):
    """k perturbed trials per iteration, a finite-difference gradient, a fixed-size step."""

    name = "pgrl"
    summary_line = "policy-gradient RL of Kohl & Stone as in Tapus 2008 Fig. 4"
    # Tapus report neither k nor eta: k = 3 trials per iteration with 30 s windows gives ten
    # iterations in a 15-minute session; eta = 1 makes each step one epsilon long, i.e. one
    # level for the paper's ordinal parameters (Table I). docs/adaptation.md says why.
    option_defaults = MappingProxyType({"perturbations": 3, "eta": 1.0})
    session_options = MappingProxyType(
        {
            "perturbations": {
                "type": "integer",
                "ge": 1,
                "le": 20,
                "description": "trials per iteration (default 3)",
            },
            "eta": {
                "type": "number",
                "gt": 0,
                "le": 10,
                "description": "step length in epsilons (default 1)",
            },
        }
    )
    # The next session starts from the policy: the patient's last, or the population's.
    carries_prior = True

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        k, eta = self.options["perturbations"], self.options["eta"]
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise AdaptationError(f"pgrl: perturbations must be a whole number >= 1, not {k!r}")
        if isinstance(eta, bool) or not isinstance(eta, int | float) or not eta > 0:
            raise AdaptationError(f"pgrl: eta must be a positive number, not {eta!r}")
        self.k = k
        self.eta = float(eta)
        self.epsilon = np.array([float(p.step) for p in space.parameters])
        self.policy = np.array([float(v) for v in self.start])
        self.iteration = 0
        self.trials: list[Behaviour] = []
        self.rewards: list[float] = []

    def _base(self) -> Behaviour:
        return self.space.realise(self.policy)

    def _perturb(self) -> list[Behaviour]:
        """Fig. 4 steps 6-11: add -eps, 0 or +eps to each parameter, at random."""
        r = self.rng.integers(-1, 2, size=(self.k, len(self.space)))
        trials = []
        for row in r:
            moved = [
                p.clip(x + e * s)
                for p, x, e, s in zip(
                    self.space.parameters, self.policy, self.epsilon, row, strict=True
                )
            ]
            trials.append(self.space.realise(moved))
        return trials

    def _choose(self) -> Behaviour:
        if not self.trials:
            self.trials = self._perturb()
        return self.trials[len(self.rewards)]

    def _learn(
        self, behaviour: Behaviour, reward: float, counted: Counted | None
    ) -> dict[str, Any] | None:
        self.rewards.append(reward)
        if len(self.rewards) < self.k:
            return None
        return self._step()

    def _step(self) -> dict[str, Any]:
        base = np.array(self._base(), dtype=float)
        trials = np.array(self.trials, dtype=float)
        # A trial's sign is where it actually ran relative to the current behaviour, so a
        # move clipped at the end of a range counts as unperturbed.
        signs = np.sign(np.round(trials - base, 9)).astype(int)
        rewards = np.array(self.rewards)
        averages = sign_averages(signs, rewards)
        gradient = np.array([partial_derivative(*a) for a in averages])
        step = normalised_step(gradient, self.eta, self.epsilon)
        before = self.policy.copy()
        self.policy = np.array(
            [p.clip(x) for p, x in zip(self.space.parameters, self.policy + step, strict=True)]
        )
        self.iteration += 1
        record = {
            "iteration": self.iteration,
            "policy_before": before.tolist(),
            "trials": [list(t) for t in self.trials],
            "perturbations": signs.tolist(),
            "rewards": rewards.tolist(),
            "averages": {
                name: {"plus": a[0], "zero": a[1], "minus": a[2]}
                for name, a in zip(self.space.names, averages, strict=True)
            },
            "gradient": gradient.tolist(),
            "step": step.tolist(),
            "policy_after": self.policy.tolist(),
            "behaviour_after": list(self._base()),
        }
        self.trials, self.rewards = [], []
        return record

    def best(self) -> Behaviour:
        return self._base()

    def summary(self) -> dict[str, Any]:
        return {
            **super().summary(),
            "iteration": self.iteration,
            "policy": self.policy.tolist(),
            "trial": len(self.rewards) + (1 if self._pending is not None else 0),
            "trials_per_iteration": self.k,
        }

    def _state(self) -> dict[str, Any]:
        return {
            "policy": self.policy.tolist(),
            "iteration": self.iteration,
            "trials": [list(t) for t in self.trials],
            "rewards": list(self.rewards),
        }

    def _restore(self, state: dict[str, Any]) -> None:
        self.policy = np.array(state["policy"], dtype=float)
        self.iteration = int(state["iteration"])
        self.trials = [self.space.check(t) for t in state["trials"]]
        self.rewards = [float(r) for r in state["rewards"]]

    @classmethod
    def patient_options(cls, space: Space, last: dict[str, Any]) -> dict[str, Any]:
        """The patient's last policy is where the next session starts."""
        return {"start": space.check(last["best"])}

    @classmethod
    def population_options(cls, space: Space, others: list[dict[str, Any]]) -> dict[str, Any]:
        """A first session starts, per parameter, at the level most patients ended at."""
        if not others:
            return {}
        return {"start": population_start(space, [space.check(o["best"]) for o in others])}


def population_start(space: Space, finals: list[Behaviour]) -> Behaviour:
    """Per parameter, the level most of the other patients ended at (the initial on a tie)."""
    chosen = []
    for i, p in enumerate(space.parameters):
        counts = Counter(b[i] for b in finals)
        initial = p.initial
        chosen.append(max(counts, key=lambda v: (counts[v], v == initial)))
    return space.check(chosen)

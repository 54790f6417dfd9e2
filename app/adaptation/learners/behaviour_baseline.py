"""PGRL per parameter, on rewards less a baseline per interaction behaviour."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.base import Counted, Learner
from app.adaptation.learners.pgrl import partial_derivative, sign_averages
from app.adaptation.space import Behaviour, Space

# Windows without a scheduled behaviour (check_learner's, a protocol with no schedule)
# share one baseline and use every parameter.
EVERY_BEHAVIOUR = "*"


def behaviour_run(space: Space, counted: Counted | None) -> tuple[str, list[int]]:
    """Which behaviour a window ran (its schedule's key) and the parameters it used."""
    context = counted.context if counted is not None else None
    key = str(context["key"]) if context and "key" in context else EVERY_BEHAVIOUR
    if context and "active_parameters" in context:
        return key, [space.index(n) for n in context["active_parameters"]]
    return key, list(range(len(space)))


def moved(space: Space, policy: Any, steps: Any) -> Behaviour:
    """The policy moved by ``steps``, each parameter kept within its bounds."""
    return space.realise(
        [p.clip(x + d) for p, x, d in zip(space.parameters, policy, steps, strict=True)]
    )


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise AdaptationError(f"pgrl-baseline: {name} must be a positive number, not {value!r}")
    return float(value)


class BehaviourBaseline(Learner):
    """Kohl & Stone's trials and sign groups, judged per parameter on advantages.

    Mitsunaga 2008's rewards differ by behaviour more than by parameters (a hug moves the
    person, a monologue does not), and a behaviour uses only its own distance (Fig. 3(b)).
    PGRL averages ten mixed behaviours over all six parameters, so a distance moves on the
    one or two trials that used it and the spread between behaviours. Here a window's
    reward less its behaviour's running mean (Williams 1992's baseline, one per behaviour)
    goes only to the parameters the behaviour used; each parameter steps by eta epsilon
    once ``trials`` windows used it, in the direction Fig. 2's sign groups give.
    """

    name = "pgrl-baseline"
    summary_line = "PGRL per parameter on rewards less a per-behaviour baseline (Mitsunaga 2008)"
    # trials: 6 windows that used a parameter (the hug's distance, one behaviour in ten,
    # gets three steps in 30 minutes); eta 0.5: half an epsilon per step, as PGRL's six-way
    # normalised step gives each parameter about 0.4; baseline_rate 0.3: a behaviour's
    # baseline follows the policy over its last few runs. docs/mitsunaga.md compares.
    option_defaults = MappingProxyType({"trials": 6, "eta": 0.5, "baseline_rate": 0.3})

    def __init__(self, space: Space, rng: np.random.Generator, **options: Any) -> None:
        super().__init__(space, rng, **options)
        trials = self.options["trials"]
        if isinstance(trials, bool) or not isinstance(trials, int) or trials < 2:
            raise AdaptationError(
                f"pgrl-baseline: trials must be a whole number >= 2, not {trials!r}"
            )
        self.trials = trials
        self.eta = _number("eta", self.options["eta"])
        self.baseline_rate = _number("baseline_rate", self.options["baseline_rate"])
        if self.baseline_rate > 1:
            raise AdaptationError("pgrl-baseline: baseline_rate must be at most 1")
        self.epsilon = np.array([float(p.step) for p in space.parameters])
        self.policy = np.array([float(v) for v in self.start])
        self.baselines: dict[str, float] = {}
        # Per parameter, the (sign the trial moved it, advantage) of windows that used it.
        self.evidence: list[list[list[float]]] = [[] for _ in space.parameters]
        self.steps = 0

    def _choose(self) -> Behaviour:
        """Fig. 2: -eps, 0 or +eps on each parameter, at random."""
        signs = self.rng.integers(-1, 2, size=len(self.space))
        return moved(self.space, self.policy, self.epsilon * signs)

    def _learn(
        self, behaviour: Behaviour, reward: float, counted: Counted | None
    ) -> dict[str, Any] | None:
        key, active = behaviour_run(self.space, counted)
        baseline = self.baselines.get(key)
        self.baselines[key] = (
            reward if baseline is None else baseline + self.baseline_rate * (reward - baseline)
        )
        if baseline is None:
            return None  # the behaviour's first run only sets its baseline
        base = np.array(self.best(), dtype=float)
        # Where the trial actually ran: a move clipped at a bound counts as unperturbed.
        signs = np.sign(np.round(np.array(behaviour, dtype=float) - base, 9)).astype(int)
        stepped = {}
        for j in active:
            self.evidence[j].append([float(signs[j]), reward - baseline])
            if len(self.evidence[j]) < self.trials:
                continue
            rows = np.array(self.evidence[j])
            ((plus, zero, minus),) = sign_averages(rows[:, :1].astype(int), rows[:, 1])
            derivative = partial_derivative(plus, zero, minus)
            step = float(np.sign(derivative)) * self.eta * self.epsilon[j]
            parameter = self.space.parameters[j]
            before = float(self.policy[j])
            self.policy[j] = parameter.clip(before + step)
            self.evidence[j] = []
            stepped[parameter.name] = {
                "plus": plus,
                "zero": zero,
                "minus": minus,
                "before": before,
                "after": float(self.policy[j]),
            }
        if not stepped:
            return None
        self.steps += 1
        return {
            "iteration": self.steps,
            "behaviour_key": key,
            "stepped": stepped,
            "behaviour_after": list(self.best()),
        }

    def best(self) -> Behaviour:
        return self.space.realise(self.policy)

    def summary(self) -> dict[str, Any]:
        return {
            **super().summary(),
            "iteration": self.steps,
            "policy": self.policy.tolist(),
            "evidence": {n: len(e) for n, e in zip(self.space.names, self.evidence, strict=True)},
            "trials_per_step": self.trials,
        }

    def _state(self) -> dict[str, Any]:
        return {
            "policy": self.policy.tolist(),
            "baselines": dict(self.baselines),
            "evidence": [[list(r) for r in e] for e in self.evidence],
            "steps": self.steps,
        }

    def _restore(self, state: dict[str, Any]) -> None:
        self.policy = np.array(state["policy"], dtype=float)
        self.baselines = {k: float(v) for k, v in state["baselines"].items()}
        self.evidence = [[[float(x) for x in r] for r in e] for e in state["evidence"]]
        self.steps = int(state["steps"])

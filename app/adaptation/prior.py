"""Priors from earlier sessions: the patient's own, aged, or the clinic population's.

A Thompson prior is, per parameter, a table over [preferred level][sensitivity] (the
learner's grid, ``SENSITIVITIES``), in the form ``{"sensitivities": [...], "parameters":
{name: [[...], ...]}}``. It is a product of per-parameter tables, like the learner's
posterior marginals it comes from; the base rate and the fatigue are never carried (a
patient may be slower, faster or more tired today).

- A patient's last session: its posterior marginals raised to the power ``DISCOUNT``
  (each earlier window weighs half a window of today's; evidence k sessions old weighs
  DISCOUNT**k), mixed with ``FLOOR`` of the uniform table so that a preference that has
  changed is never ruled out and today's windows can overturn it within the session.
- The population: the mean of other patients' final marginals (an empirical-Bayes
  estimate of how preferred levels and sensitivities are spread among patients like this
  one), shrunk towards the uniform table with the weight of ``POPULATION_PSEUDO`` patients.

A PGRL prior is the behaviour to start from (its ``start`` option): the patient's last
policy, or per parameter the level most patients ended at.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.thompson import SENSITIVITIES
from app.adaptation.space import Behaviour, OrdinalParameter, Space

DISCOUNT = 0.5
FLOOR = 0.05
POPULATION_PSEUDO = 5.0


def check_prior(space: Space, prior: Any) -> dict[str, np.ndarray]:
    """The prior's tables by parameter name, or an error that says what is wrong."""
    if not isinstance(prior, dict) or set(prior) != {"sensitivities", "parameters"}:
        raise AdaptationError(
            "a thompson prior is {'sensitivities': [...], 'parameters': {name: table}}"
        )
    if [float(s) for s in prior["sensitivities"]] != list(SENSITIVITIES):
        raise AdaptationError(
            f"the prior's sensitivities {prior['sensitivities']} are not the learner's "
            f"grid {list(SENSITIVITIES)}"
        )
    tables = prior["parameters"]
    if not isinstance(tables, dict) or set(tables) != set(space.names):
        raise AdaptationError(f"the prior needs a table for each of {', '.join(space.names)}")
    result = {}
    for p in space.parameters:
        assert isinstance(p, OrdinalParameter)
        try:
            table = np.array(tables[p.name], dtype=float)
        except (TypeError, ValueError):
            raise AdaptationError(f"the prior's {p.name} table is not numbers") from None
        if table.shape != (p.size, len(SENSITIVITIES)):
            raise AdaptationError(
                f"the prior's {p.name} table must be {p.size} levels x "
                f"{len(SENSITIVITIES)} sensitivities"
            )
        if not np.all(np.isfinite(table)) or np.any(table < 0) or not table.sum() > 0:
            raise AdaptationError(f"the prior's {p.name} table must be >= 0 and not all 0")
        result[p.name] = table / table.sum()
    return result


def _uniform(p: OrdinalParameter) -> np.ndarray:
    return np.full((p.size, len(SENSITIVITIES)), 1.0 / (p.size * len(SENSITIVITIES)))


def _as_prior(tables: dict[str, np.ndarray]) -> dict[str, Any]:
    return {
        "sensitivities": list(SENSITIVITIES),
        "parameters": {name: table.tolist() for name, table in tables.items()},
    }


def carried_prior(space: Space, marginals: dict[str, Any]) -> dict[str, Any]:
    """A patient's next-session prior from their last session's posterior marginals."""
    tables = check_prior(space, {"sensitivities": list(SENSITIVITIES), "parameters": marginals})
    aged = {}
    for p in space.parameters:
        assert isinstance(p, OrdinalParameter)
        powered = tables[p.name] ** DISCOUNT
        aged[p.name] = (1 - FLOOR) * powered / powered.sum() + FLOOR * _uniform(p)
    return _as_prior(aged)


def population_prior(space: Space, finals: list[dict[str, Any]]) -> dict[str, Any]:
    """A first-session prior from other patients' last posterior marginals."""
    if not finals:
        raise AdaptationError("a population prior needs at least one finished session")
    n = len(finals)
    shrink = POPULATION_PSEUDO / (n + POPULATION_PSEUDO)
    tables = [
        check_prior(space, {"sensitivities": list(SENSITIVITIES), "parameters": m}) for m in finals
    ]
    mixed = {}
    for p in space.parameters:
        assert isinstance(p, OrdinalParameter)
        mean = sum(t[p.name] for t in tables) / n
        mixed[p.name] = (1 - shrink) * mean + shrink * _uniform(p)
    return _as_prior(mixed)


def population_start(space: Space, finals: list[Behaviour]) -> Behaviour:
    """Per parameter, the level most of the other patients ended at (PGRL's start)."""
    if not finals:
        raise AdaptationError("a population start needs at least one finished session")
    chosen = []
    for i, p in enumerate(space.parameters):
        counts = Counter(b[i] for b in finals)
        initial = p.initial
        chosen.append(max(counts, key=lambda v: (counts[v], v == initial)))
    return space.check(chosen)

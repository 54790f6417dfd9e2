"""Priors from earlier sessions: the patient's own, aged, or the clinic population's.

A Thompson prior is, per parameter, a table over [preferred level][sensitivity] (the
learner's grid, ``SENSITIVITIES``), in the form ``{"sensitivities": [...], "parameters":
{name: [[...], ...]}, "rate": fresh exercises per minute (optional), "rate_shape": its
Gamma shape (a population's only)}``. It is a product of per-parameter tables, like the
learner's posterior marginals it comes from; fatigue is never carried (a patient may be
more tired today), and the rate only as a prior on today's, as wide as the day-to-day spread
(a patient may be slower or faster today).

- A patient's last session: its posterior marginals, aged by mixing in ``FLOOR`` of the
  uniform table (a 5 % chance per session that the preference has changed, so evidence k
  sessions old keeps 0.95**k of its weight and a changed preference is never ruled out),
  and the last session's fresh rate: a patient doing much worse than that today makes the
  learner explore on today's evidence alone (``Thompson.surprised``). Raising the
  marginals to a power below 1 as well (0.5, 0.8) cost 0.02-0.05 of the oracle in the
  second and third sessions on ``tapus2008`` (30 patients, seed 3).
- The population: how preferred levels and sensitivities are spread among patients like
  this one, fitted to other patients' final marginals by empirical Bayes
  (``population_spread``: EM from the mean of their posteriors, which alone would count
  each patient's own uncertainty as spread between patients), shrunk towards the uniform
  table with the weight of ``POPULATION_PSEUDO`` patients, and their fresh rates as a
  Gamma prior on the newcomer's (``population_rate``): knowing roughly how fast patients
  like this one are, the first windows tell a poor behaviour from a slow patient
  (docs/adaptation.md, "What the population prior is built from").

Each learner says what its priors are (``Learner.patient_options``, ``population_options``);
this module is the Thompson learners' (both versions share the grid and the format).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners.thompson import SENSITIVITIES
from app.adaptation.space import OrdinalParameter, Space

FLOOR = 0.05
POPULATION_PSEUDO = 5.0
# Steps of the EM fit of how patients are spread over [preferred level][sensitivity], from
# the mean of their posteriors: 3 and 10 steps gained less, 50 about as much, and 200 (near
# convergence, sparse where few patients were seen) did worse (docs/adaptation.md).
POPULATION_EM_STEPS = 20
# How far one session's estimate of a patient's fresh rate is from the truth, as a spread of
# log rates: 0.13-0.22 in six simulated populations of 19-31 patients (tapus2008, seeds 7,
# 11, 23), more than patients differ (0.12-0.15 for 25-40 a minute). The estimates' spread
# holds both, so the between-patient spread is what is left when this is taken out.
RATE_ESTIMATE_SPREAD = 0.19
# Never surer of a newcomer's rate than within 18 % (a Gamma shape of 32): at 48 and 64
# weak-preferences fell below not adapting (docs/adaptation.md).
POPULATION_RATE_SHAPE = 32.0


def check_prior(space: Space, prior: Any) -> dict[str, np.ndarray]:
    """The prior's tables by parameter name, or an error that says what is wrong."""
    if (
        not isinstance(prior, dict)
        or not {"sensitivities", "parameters"} <= set(prior)
        or (set(prior) - {"sensitivities", "parameters", "rate", "rate_shape"})
    ):
        raise AdaptationError(
            "a thompson prior is {'sensitivities': [...], 'parameters': {name: table}, "
            "'rate': fresh exercises per minute (optional), 'rate_shape': its Gamma shape "
            "(optional, a population's)}"
        )
    for key in ("rate", "rate_shape"):
        value = prior.get(key)
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < 1e4
        ):
            raise AdaptationError(f"the prior's {key} must be a positive number, not {value!r}")
    if "rate_shape" in prior and prior.get("rate") is None:
        raise AdaptationError("the prior's rate_shape needs its rate")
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


def carried_prior(
    space: Space, marginals: dict[str, Any], rate: float | None = None
) -> dict[str, Any]:
    """A patient's next-session prior from their last session's posterior marginals.

    ``rate``, the last session's fresh rate, is not a prior on today's (the base rate is
    free); it tells the learner when the patient does much worse than expected.
    """
    tables = check_prior(space, {"sensitivities": list(SENSITIVITIES), "parameters": marginals})
    aged = {}
    for p in space.parameters:
        assert isinstance(p, OrdinalParameter)
        aged[p.name] = (1 - FLOOR) * tables[p.name] + FLOOR * _uniform(p)
    prior = _as_prior(aged)
    if rate is not None:
        prior["rate"] = rate
    return prior


def population_rate(rates: list[float]) -> dict[str, float]:
    """Other patients' fresh rates as a Gamma prior on a new patient's: mean and shape.

    A Gamma of shape k has a log spread of about 1/sqrt(k): the shape is 1 / the variance
    of the log rates between patients, that of the estimates less their own error
    (``RATE_ESTIMATE_SPREAD``), never above ``POPULATION_RATE_SHAPE``.
    """
    between = float(np.var(np.log(rates), ddof=1)) - RATE_ESTIMATE_SPREAD**2
    shape = min(POPULATION_RATE_SHAPE, 1 / between) if between > 0 else POPULATION_RATE_SHAPE
    return {"rate": float(np.mean(rates)), "rate_shape": shape}


def population_spread(tables: np.ndarray, steps: int = POPULATION_EM_STEPS) -> np.ndarray:
    """How patients are spread over a parameter's [level][sensitivity]: an empirical-Bayes fit.

    ``tables`` is [patient, level, sensitivity], each patient's posterior from a flat start,
    so proportional to their likelihood. The mean of the posteriors counts every patient's
    own uncertainty as spread between patients (20 patients who all prefer distance 1, each
    sure of it at 0.5, average to 0.5); EM steps towards the spread under which the patients'
    sessions are most likely (the nonparametric maximum likelihood mixing distribution,
    Laird 1978), which sharpens what patients share and keeps what they do not.
    """
    spread = tables.mean(axis=0)
    for _ in range(steps):
        joint = spread[None] * tables
        spread = (joint / joint.sum(axis=(1, 2), keepdims=True)).mean(axis=0)
    return spread


def population_prior(
    space: Space, finals: list[dict[str, Any]], rates: list[float] | None = None
) -> dict[str, Any]:
    """A first-session prior from other patients' last posterior marginals (and fresh rates)."""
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
        spread = population_spread(np.array([t[p.name] for t in tables]))
        mixed[p.name] = (1 - shrink) * spread + shrink * _uniform(p)
    prior = _as_prior(mixed)
    # Only when every patient gave one: then the rate is an aggregate of as many patients as
    # the tables (the server asks for at least 5), never of the few that had a rate.
    if rates is not None and len(rates) == n and n >= 2:
        prior.update(population_rate(rates))
    return prior

"""The population prior: how patients like this one are spread, fitted to their sessions."""

from __future__ import annotations

import numpy as np
import pytest

from app.adaptation.learners import make_learner
from app.adaptation.learners.thompson import SENSITIVITIES
from app.adaptation.prior import (
    POPULATION_PSEUDO,
    POPULATION_RATE_SHAPE,
    RATE_ESTIMATE_SPREAD,
    population_prior,
    population_spread,
)
from app.adaptation.rng import generator
from app.adaptation.tapus import TAPUS_EXP1

EXTROVERT = TAPUS_EXP1.space("extrovert")
S = len(SENSITIVITIES)


def posterior(levels: int, preferred: int, sure: float) -> np.ndarray:
    """A patient's [level][sensitivity] posterior: ``sure`` on their preferred level."""
    peaks = np.full(levels, (1 - sure) / (levels - 1))
    peaks[preferred - 1] = sure
    return np.outer(peaks, np.full(S, 1 / S))


def peaks(table) -> np.ndarray:
    return np.asarray(table).sum(axis=1)


def test_what_every_patient_shares_is_not_diluted_by_each_ones_uncertainty():
    # Twenty patients who all prefer level 1, each only half sure of it after one session.
    shared = np.array([posterior(3, 1, 0.5)] * 20)
    assert peaks(shared.mean(axis=0))[0] == pytest.approx(0.5)  # the mean of posteriors
    assert peaks(population_spread(shared))[0] > 0.9


def test_what_patients_do_not_share_stays_spread():
    # Twelve sure of level 1, eight of level 3: the fit keeps both, in those shares.
    split = np.array([posterior(3, 1, 0.9)] * 12 + [posterior(3, 3, 0.9)] * 8)
    fitted = peaks(population_spread(split))
    assert fitted[0] == pytest.approx(0.6, abs=0.02)
    assert fitted[2] == pytest.approx(0.4, abs=0.02)


def test_the_fitted_prior_is_still_shrunk_towards_the_uniform():
    flat = make_learner("thompson", EXTROVERT, generator(0)).marginals()
    sure = {name: posterior(len(t), 1, 0.99).tolist() for name, t in flat.items()}
    prior = population_prior(EXTROVERT, [sure] * 5)
    style = peaks(prior["parameters"]["style"])
    # Five patients against POPULATION_PSEUDO uniform ones: no level is ruled out.
    uniform_share = POPULATION_PSEUDO / (5 + POPULATION_PSEUDO) / 4
    assert style[1:] == pytest.approx([uniform_share] * 3, abs=0.01)


def test_the_population_rate_prior_is_as_wide_as_patients_differ_not_as_their_estimates():
    flat = make_learner("thompson", EXTROVERT, generator(0)).marginals()
    rates = [16.0, 24.0, 30.0, 38.0, 56.0]
    prior = population_prior(EXTROVERT, [flat] * 5, rates)
    assert prior["rate"] == pytest.approx(32.8)
    # The spread of log rates, less one session's own error in estimating a rate.
    between = np.var(np.log(rates), ddof=1) - RATE_ESTIMATE_SPREAD**2
    assert prior["rate_shape"] == pytest.approx(1 / between)
    # Rates no more spread than their estimates' error: patients as alike as can be told,
    # yet never an exact rate.
    alike = population_prior(EXTROVERT, [flat] * 5, [26.0, 30.0, 34.0, 28.0, 32.0])
    assert alike["rate_shape"] == POPULATION_RATE_SHAPE

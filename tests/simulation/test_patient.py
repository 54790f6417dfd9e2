"""The simulated patient: expected counts from the rate model, random counts, personality."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.adaptation.errors import AdaptationError
from app.adaptation.protocols import PROTOCOLS
from app.adaptation.rng import generator
from app.adaptation.space import OrdinalParameter, Space
from app.simulation.patient import SimulatedPatient, personality_of

SPACE = Space(
    (
        OrdinalParameter(name="style", title="Style", labels=("a", "b", "c", "d")),
        OrdinalParameter(name="speed", title="Speed", labels=("slow", "medium", "fast")),
    )
)


def make_patient(**changes) -> SimulatedPatient:
    fields = {
        "extraversion": 15.0,
        "preferred": {"style": 1.0, "speed": 3.0},
        "sensitivity": {"style": 0.4, "speed": 0.2},
        "rate": 30.0,
        "fatigue": 0.0,
        "distraction_drop": 0.0,
        "distraction_seconds": 0.0,
        "overdispersion": 0.0,
        "pencil_grams": 6.0,
    }
    fields.update(changes)
    return SimulatedPatient(**fields)


NEVER_CHANGED = -math.inf


def numeric_expected(patient: SimulatedPatient, match: float, start, end, changed_at) -> float:
    """Trapezoid integral of the rate in the patient module's docstring, on a fine grid."""
    t = np.linspace(start, end, 400_001)
    distracted = (t >= changed_at) & (t - changed_at < patient.distraction_seconds)
    rate = (
        patient.rate
        / 60.0
        * match
        * np.exp(-patient.fatigue * t / 60.0)
        * (1.0 - patient.distraction_drop * distracted)
    )
    return float(np.trapezoid(rate, t))


# --- match ---------------------------------------------------------------------------


def test_match_is_one_at_the_preferred_behaviour():
    assert make_patient().match(SPACE, (1, 3)) == 1.0


def test_match_multiplies_the_loss_per_step_over_parameters():
    patient = make_patient()
    # style 3 is 2 steps from 1, speed 2 is 1 step from 3: 0.6 * 0.6 * 0.8
    assert patient.match(SPACE, (3, 2)) == pytest.approx(0.288)
    # one step in style only
    assert patient.match(SPACE, (2, 3)) == pytest.approx(0.6)
    # three steps in style and two in speed: 0.6**3 * 0.8**2
    assert patient.match(SPACE, (4, 1)) == pytest.approx(0.216 * 0.64)


def test_match_of_a_parameter_without_sensitivity_is_one():
    patient = make_patient(sensitivity={"style": 0.4})
    assert patient.match(SPACE, (1, 1)) == 1.0


@given(style=st.integers(1, 4), speed=st.integers(1, 3))
def test_match_falls_with_every_step_away(style, speed):
    patient = make_patient()
    here = patient.match(SPACE, (style, speed))
    assert 0 < here <= 1
    if style < 4:
        # style 1 is preferred, so a higher style is further away
        assert patient.match(SPACE, (style + 1, speed)) < here
    if speed > 1:
        # speed 3 is preferred, so a lower speed is further away
        assert patient.match(SPACE, (style, speed - 1)) < here


def test_unordered_parameter_counts_any_other_level_as_one_step():
    space = PROTOCOLS["tapus-exp2"].space("extrovert")
    assert space["voice"].ordered is False
    patient = make_patient(
        preferred={"voice": 1.0, "distance": 1.0, "speed": 1.0},
        sensitivity={"voice": 0.3, "distance": 0.1, "speed": 0.2},
    )
    for voice in (2, 3, 4):
        assert patient.match(space, (voice, 1, 1)) == pytest.approx(0.7)
    # the ordered distance, by contrast, counts two levels as two steps
    assert patient.match(space, (1, 3, 1)) == pytest.approx(0.9**2)
    assert patient.match(space, (4, 3, 1)) == pytest.approx(0.7 * 0.9**2)


# --- expected ------------------------------------------------------------------------


def test_expected_without_fatigue_or_distraction_is_rate_times_match_times_time():
    patient = make_patient(rate=30.0)
    assert patient.expected(SPACE, (1, 3), 0.0, 30.0, NEVER_CHANGED) == pytest.approx(15.0)
    assert patient.expected(SPACE, (3, 2), 0.0, 30.0, NEVER_CHANGED) == pytest.approx(
        30.0 / 60.0 * 0.288 * 30.0
    )
    # the same length later in the session gives the same count with no fatigue
    assert patient.expected(SPACE, (3, 2), 600.0, 630.0, NEVER_CHANGED) == pytest.approx(
        30.0 / 60.0 * 0.288 * 30.0
    )


def test_expected_of_an_empty_window_is_zero():
    assert make_patient(fatigue=0.1).expected(SPACE, (1, 3), 60.0, 60.0, NEVER_CHANGED) == 0.0


@pytest.mark.parametrize(("start", "end"), [(0.0, 30.0), (120.0, 300.0), (840.0, 900.0)])
@pytest.mark.parametrize("fatigue", [0.015, 0.05, 0.5])
def test_fatigue_integral_matches_a_numeric_integral(start, end, fatigue):
    patient = make_patient(fatigue=fatigue)
    got = patient.expected(SPACE, (2, 2), start, end, NEVER_CHANGED)
    want = numeric_expected(patient, 0.6 * 0.8, start, end, NEVER_CHANGED)
    assert got == pytest.approx(want, rel=1e-6)
    # fatigue only ever lowers the count
    assert got < make_patient().expected(SPACE, (2, 2), start, end, NEVER_CHANGED)


def test_fatigue_halves_the_rate_after_ln2_over_f_minutes():
    fatigue = 0.05
    patient = make_patient(fatigue=fatigue)
    minutes = math.log(2) / fatigue
    t = minutes * 60.0
    early = patient.expected(SPACE, (1, 3), 0.0, 1.0, NEVER_CHANGED)
    late = patient.expected(SPACE, (1, 3), t, t + 1.0, NEVER_CHANGED)
    assert late / early == pytest.approx(0.5, rel=1e-6)


def test_distraction_subtracts_drop_times_its_seconds_when_the_change_is_in_the_window():
    patient = make_patient(rate=30.0, distraction_drop=0.3, distraction_seconds=8.0)
    got = patient.expected(SPACE, (1, 3), 60.0, 90.0, 60.0)
    assert got == pytest.approx(30.0 / 60.0 * (30.0 - 0.3 * 8.0))


def test_distraction_that_began_before_the_window_only_counts_its_remaining_seconds():
    patient = make_patient(rate=30.0, distraction_drop=0.3, distraction_seconds=8.0)
    # changed 5 s before the window: 3 distracted seconds remain inside it
    got = patient.expected(SPACE, (1, 3), 60.0, 90.0, 55.0)
    assert got == pytest.approx(30.0 / 60.0 * (30.0 - 0.3 * 3.0))


def test_distraction_long_before_the_window_changes_nothing():
    patient = make_patient(rate=30.0, distraction_drop=0.3, distraction_seconds=8.0)
    undistracted = patient.expected(SPACE, (1, 3), 60.0, 90.0, NEVER_CHANGED)
    assert patient.expected(SPACE, (1, 3), 60.0, 90.0, 0.0) == pytest.approx(undistracted)
    assert undistracted == pytest.approx(15.0)


def test_distraction_longer_than_the_window_covers_all_of_it():
    patient = make_patient(rate=30.0, distraction_drop=0.5, distraction_seconds=100.0)
    got = patient.expected(SPACE, (1, 3), 60.0, 90.0, 60.0)
    assert got == pytest.approx(15.0 * 0.5)


@pytest.mark.parametrize("changed_at", [100.0, 95.0, 125.0, NEVER_CHANGED])
def test_fatigue_and_distraction_together_match_a_numeric_integral(changed_at):
    patient = make_patient(rate=24.0, fatigue=0.04, distraction_drop=0.4, distraction_seconds=10.0)
    got = patient.expected(SPACE, (4, 1), 100.0, 130.0, changed_at)
    match = 0.6**3 * 0.8**2
    want = numeric_expected(patient, match, 100.0, 130.0, changed_at)
    assert got == pytest.approx(want, rel=1e-4)


# --- random counts -------------------------------------------------------------------


def draws(patient: SimulatedPatient, n: int, seed: int) -> np.ndarray:
    rng = generator(seed)
    return np.array(
        [patient.exercises(SPACE, (3, 2), 60.0, 90.0, 60.0, rng) for _ in range(n)],
        dtype=float,
    )


def test_exercises_are_whole_numbers_at_least_zero():
    patient = make_patient(overdispersion=0.5)
    rng = generator(3)
    counts = [patient.exercises(SPACE, (4, 1), 0.0, 30.0, NEVER_CHANGED, rng) for _ in range(200)]
    assert all(isinstance(c, int) and c >= 0 for c in counts)


def test_mean_of_many_counts_is_close_to_expected():
    patient = make_patient(rate=60.0, fatigue=0.02, distraction_drop=0.3, distraction_seconds=8.0)
    mean = patient.expected(SPACE, (3, 2), 60.0, 90.0, 60.0)
    n = 4000
    counts = draws(patient, n, seed=11)
    standard_error = math.sqrt(mean / n)
    assert abs(counts.mean() - mean) < 4 * standard_error
    # a Poisson count's variance is its mean
    assert counts.var(ddof=1) == pytest.approx(mean, rel=0.15)


def test_overdispersion_raises_the_variance_but_not_the_mean():
    k = 0.5
    plain = make_patient(rate=60.0)
    noisy = make_patient(rate=60.0, overdispersion=k)
    mean = plain.expected(SPACE, (3, 2), 60.0, 90.0, 60.0)
    n = 4000
    plain_counts = draws(plain, n, seed=5)
    noisy_counts = draws(noisy, n, seed=5)
    assert noisy_counts.var(ddof=1) > 3 * plain_counts.var(ddof=1)
    # Poisson-Gamma: variance = mean + k * mean**2
    assert noisy_counts.var(ddof=1) == pytest.approx(mean + k * mean**2, rel=0.2)
    noisy_standard_error = math.sqrt((mean + k * mean**2) / n)
    assert abs(noisy_counts.mean() - mean) < 4 * noisy_standard_error


def test_same_seed_gives_the_same_counts():
    patient = make_patient(overdispersion=0.1)
    assert list(draws(patient, 50, seed=9)) == list(draws(patient, 50, seed=9))


# --- personality and preference --------------------------------------------------------


def test_personality_from_extraversion():
    assert personality_of(12) == "extrovert"
    assert personality_of(11.9) == "introvert"
    assert personality_of(0) == "introvert"
    assert personality_of(24) == "extrovert"
    assert make_patient(extraversion=12.0).personality == "extrovert"
    assert make_patient(extraversion=11.9).personality == "introvert"


def test_to_json_includes_the_personality_and_every_field():
    data = make_patient(extraversion=11.9).to_json()
    assert data["personality"] == "introvert"
    assert data["preferred"] == {"style": 1.0, "speed": 3.0}
    assert data["rate"] == 30.0


def test_preference_gives_the_preferred_levels_in_space_order():
    patient = make_patient(preferred={"speed": 2.0, "style": 4.0})
    assert patient.preference(SPACE) == (4, 2)
    assert all(isinstance(v, int) for v in patient.preference(SPACE))


def test_preference_names_a_missing_parameter():
    space = PROTOCOLS["tapus-exp2"].space("extrovert")
    patient = make_patient(preferred={"style": 1.0, "distance": 1.0, "speed": 1.0})
    with pytest.raises(AdaptationError, match="voice"):
        patient.preference(space)


def test_preference_outside_the_space_is_refused():
    patient = make_patient(preferred={"style": 5.0, "speed": 1.0})
    with pytest.raises(AdaptationError, match="style"):
        patient.preference(SPACE)


def test_patient_is_immutable():
    patient = make_patient()
    with pytest.raises(AttributeError):
        patient.rate = 10.0  # type: ignore[misc]
    assert replace(patient, rate=10.0).rate == 10.0

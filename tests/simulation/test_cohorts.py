"""Cohorts: the built-in ones sample valid patients; malformed files are refused by field."""

from __future__ import annotations

import copy
import json
import math
from importlib import resources

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.adaptation.errors import UnknownNameError
from app.adaptation.learners.thompson import SENSITIVITIES
from app.adaptation.protocols import EXERCISE_PROTOCOLS, PROTOCOLS
from app.adaptation.rng import generator
from app.adaptation.tapus import TAPUS_EXP1
from app.simulation.cohorts import (
    BUILTIN,
    PER_PARAMETER,
    SCALARS,
    Cohort,
    CohortError,
    builtin_cohort,
    load_cohort_file,
)
from app.simulation.patient import personality_of

VALID = {
    "name": "test",
    "description": "a small valid cohort",
    "patient": {
        "extraversion": {"uniform": [0, 24]},
        "rate": {"uniform": [10, 20]},
        "fatigue": 0.01,
        "distraction_drop": 0.3,
        "distraction_seconds": 8,
        "overdispersion": 0.0,
        "pencil_grams": 6,
        "preferred": {
            "style": {"choice": {"1": 0.5, "2": 0.5}},
            "voice": 3,
            "distance": 1,
            "speed": {"choice": {"2": 0.4, "3": 0.6}},
        },
        "sensitivity": {"style": 0.4, "voice": 0.3, "distance": 0.1, "speed": 0.2},
    },
}


def valid() -> dict:
    return copy.deepcopy(VALID)


def raw_builtin(name: str) -> dict:
    text = resources.files("app.simulation").joinpath(f"cohorts/{name}.json").read_text()
    return json.loads(text)


def in_spec(value: float, spec) -> bool:
    """Whether a sampled value is one the spec can give."""
    if not isinstance(spec, dict):
        return value == float(spec)
    kind, body = next(iter(spec.items()))
    if kind == "uniform":
        return body[0] <= value <= body[1]
    return value in {float(k) for k in body}


def spec_for(data: dict, personality: str, field: str, parameter: str | None = None):
    override = data.get("by_personality", {}).get(personality, {})
    if parameter is None:
        return override.get(field, data["patient"][field])
    return override.get(field, {}).get(parameter, data["patient"][field][parameter])


# --- built-in cohorts ------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_cohort_samples_patients_within_its_declared_ranges(name):
    data = raw_builtin(name)
    cohort = builtin_cohort(name)
    assert cohort.name == name
    rng = generator(2024)
    for _ in range(60):
        patient = cohort.sample(rng)
        personality = patient.personality
        assert personality == personality_of(patient.extraversion)
        for field, (low, high, high_ok) in SCALARS.items():
            value = getattr(patient, field)
            assert in_spec(value, spec_for(data, personality, field)), (field, value)
            assert low <= value <= high and (high_ok or value < high), (field, value)
        for field, (low, high, high_ok) in PER_PARAMETER.items():
            values = getattr(patient, field)
            assert set(values) == set(data["patient"][field])
            for parameter, value in values.items():
                spec = spec_for(data, personality, field, parameter)
                assert in_spec(value, spec), (field, parameter, value)
                assert low <= value <= high and (high_ok or value < high), (field, value)


@pytest.mark.parametrize("name", BUILTIN)
@pytest.mark.parametrize("protocol", EXERCISE_PROTOCOLS)
def test_builtin_cohort_preferences_are_levels_of_both_protocols(name, protocol):
    cohort = builtin_cohort(name)
    rng = generator(7)
    for _ in range(60):
        patient = cohort.sample(rng)
        space = PROTOCOLS[protocol].space(patient.personality)
        preferred = patient.preference(space)
        for parameter, level in zip(space.parameters, preferred, strict=True):
            assert level in parameter.levels


@pytest.mark.parametrize("name", BUILTIN)
def test_same_seed_gives_the_same_patient(name):
    cohort = builtin_cohort(name)
    first = cohort.sample(generator(42))
    assert cohort.sample(generator(42)) == first
    assert builtin_cohort(name).sample(generator(42)).to_json() == first.to_json()
    others = [cohort.sample(generator(seed)) for seed in range(43, 48)]
    assert any(other != first for other in others)


def test_unknown_builtin_cohort_names_the_choices():
    with pytest.raises(UnknownNameError, match="tapus2008"):
        builtin_cohort("nobody")


def test_tapus2008_introverts_never_prefer_speed_level_3():
    cohort = builtin_cohort("tapus2008")
    rng = generator(1)
    patients = [cohort.sample(rng) for _ in range(400)]
    introverts = [p for p in patients if p.personality == "introvert"]
    extroverts = [p for p in patients if p.personality == "extrovert"]
    assert len(introverts) > 50 and len(extroverts) > 50
    assert all(p.preferred["speed"] != 3 for p in introverts)
    # introverts get their own choice (levels 1 and 2), extroverts the base one (2 and 3)
    assert {p.preferred["speed"] for p in introverts} == {1.0, 2.0}
    assert {p.preferred["speed"] for p in extroverts} == {2.0, 3.0}
    # fields without an override come from the base spec for both
    assert {p.preferred["voice"] for p in introverts} == {1.0, 2.0, 3.0, 4.0}


def test_by_personality_override_of_a_scalar_applies_to_that_personality_only():
    data = valid()
    data["by_personality"] = {"introvert": {"rate": 5}}
    cohort = Cohort.from_json(data)
    rng = generator(3)
    patients = [cohort.sample(rng) for _ in range(100)]
    assert {p.rate for p in patients if p.personality == "introvert"} == {5.0}
    assert all(10 <= p.rate <= 20 for p in patients if p.personality == "extrovert")


def test_choice_follows_its_probabilities():
    data = valid()
    data["patient"]["preferred"]["style"] = {"choice": {"1": 0.9, "4": 0.1}}
    cohort = Cohort.from_json(data)
    rng = generator(8)
    styles = [cohort.sample(rng).preferred["style"] for _ in range(1000)]
    share = styles.count(4.0) / len(styles)
    assert set(styles) == {1.0, 4.0}
    # binomial standard error sqrt(0.1 * 0.9 / 1000) ~ 0.0095
    assert abs(share - 0.1) < 0.04


def test_cohort_round_trips_through_json():
    cohort = builtin_cohort("strong-fatigue")
    again = Cohort.from_json(json.loads(json.dumps(cohort.to_json())))
    assert again == cohort
    assert again.sample(generator(5)) == cohort.sample(generator(5))


def test_load_cohort_file_reads_a_valid_file(tmp_path):
    path = tmp_path / "cohort.json"
    path.write_text(json.dumps(valid()))
    cohort = load_cohort_file(path)
    assert cohort.name == "test"
    patient = cohort.sample(generator(1))
    assert patient.preferred["voice"] == 3.0


@settings(max_examples=60, deadline=None)
@given(
    bounds=st.lists(
        st.floats(0, 24, allow_nan=False, allow_infinity=False), min_size=2, max_size=2
    ),
    seed=st.integers(0, 2**32),
)
def test_any_uniform_within_range_samples_within_it(bounds, seed):
    lo, hi = sorted(bounds)
    data = valid()
    data["patient"]["extraversion"] = {"uniform": [lo, hi]}
    data["patient"]["rate"] = {"uniform": [lo * 10, hi * 10]}
    data["patient"]["sensitivity"]["style"] = {"uniform": [lo / 25, hi / 25]}
    patient = Cohort.from_json(data).sample(generator(seed))
    assert lo <= patient.extraversion <= hi
    assert lo * 10 <= patient.rate <= hi * 10
    assert lo / 25 <= patient.sensitivity["style"] <= hi / 25


@settings(max_examples=40, deadline=None)
@given(
    levels=st.lists(st.integers(1, 4), min_size=1, max_size=4, unique=True),
    seed=st.integers(0, 2**32),
)
def test_any_choice_samples_one_of_its_values(levels, seed):
    data = valid()
    data["patient"]["preferred"]["style"] = {
        "choice": {str(level): 1 / len(levels) for level in levels}
    }
    patient = Cohort.from_json(data).sample(generator(seed))
    assert patient.preferred["style"] in {float(level) for level in levels}


# --- malformed cohorts ----------------------------------------------------------------


def set_path(data: dict, path: tuple, value) -> dict:
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return data


def delete_path(data: dict, path: tuple) -> dict:
    target = data
    for key in path[:-1]:
        target = target[key]
    del target[path[-1]]
    return data


MALFORMED = {
    "unknown patient field": (
        lambda d: set_path(d, ("patient", "colour"), 3),
        ["colour"],
    ),
    "unknown top-level field": (lambda d: set_path(d, ("patients",), {}), ["patients"]),
    "missing patient field": (lambda d: delete_path(d, ("patient", "rate")), ["missing", "rate"]),
    "missing name": (lambda d: delete_path(d, ("name",)), ["missing", "name"]),
    "missing patient": (lambda d: delete_path(d, ("patient",)), ["missing", "patient"]),
    "empty name": (lambda d: set_path(d, ("name",), "  "), ["name"]),
    "uniform lo above hi": (
        lambda d: set_path(d, ("patient", "rate"), {"uniform": [30, 10]}),
        ["patient.rate", "lo"],
    ),
    "uniform with one bound": (
        lambda d: set_path(d, ("patient", "rate"), {"uniform": [10]}),
        ["patient.rate", "[lo, hi]"],
    ),
    "uniform above range": (
        lambda d: set_path(d, ("patient", "extraversion"), {"uniform": [10, 25]}),
        ["patient.extraversion", "25"],
    ),
    "probabilities not adding to 1": (
        lambda d: set_path(d, ("patient", "preferred", "style"), {"choice": {"1": 0.5, "2": 0.4}}),
        ["patient.preferred.style", "0.9"],
    ),
    "negative probability": (
        lambda d: set_path(d, ("patient", "preferred", "style"), {"choice": {"1": 1.5, "2": -0.5}}),
        ["patient.preferred.style", "negative"],
    ),
    "empty choice": (
        lambda d: set_path(d, ("patient", "preferred", "style"), {"choice": {}}),
        ["patient.preferred.style"],
    ),
    "sensitivity 1.0": (
        lambda d: set_path(d, ("patient", "sensitivity", "style"), 1.0),
        ["patient.sensitivity.style", "outside"],
    ),
    "negative sensitivity": (
        lambda d: set_path(d, ("patient", "sensitivity", "speed"), -0.1),
        ["patient.sensitivity.speed", "outside"],
    ),
    "extraversion 30": (
        lambda d: set_path(d, ("patient", "extraversion"), 30),
        ["patient.extraversion", "30", "outside"],
    ),
    "fatigue 1": (
        lambda d: set_path(d, ("patient", "fatigue"), 1),
        ["patient.fatigue", "outside"],
    ),
    "choice value out of range": (
        lambda d: set_path(d, ("patient", "extraversion"), {"choice": {"12": 0.5, "40": 0.5}}),
        ["patient.extraversion", "40"],
    ),
    "non-number": (
        lambda d: set_path(d, ("patient", "rate"), "fast"),
        ["patient.rate", "'fast'", "not a number"],
    ),
    "boolean is not a number": (
        lambda d: set_path(d, ("patient", "overdispersion"), True),
        ["patient.overdispersion", "not a number"],
    ),
    "non-number probability": (
        lambda d: set_path(d, ("patient", "preferred", "style"), {"choice": {"1": "all"}}),
        ["patient.preferred.style", "not a number"],
    ),
    "choice key not a number": (
        lambda d: set_path(
            d, ("patient", "preferred", "style"), {"choice": {"one": 0.5, "2": 0.5}}
        ),
        ["patient.preferred.style", "'one'", "not a number"],
    ),
    "unknown distribution": (
        lambda d: set_path(d, ("patient", "rate"), {"normal": [10, 2]}),
        ["patient.rate", "uniform", "choice"],
    ),
    "preferred not an object": (
        lambda d: set_path(d, ("patient", "preferred"), 2),
        ["patient.preferred"],
    ),
    "empty sensitivity": (
        lambda d: set_path(d, ("patient", "sensitivity"), {}),
        ["patient.sensitivity"],
    ),
    "patient not an object": (lambda d: set_path(d, ("patient",), [1, 2]), ["patient"]),
    "by_personality unknown personality": (
        lambda d: set_path(d, ("by_personality",), {"ambivert": {"rate": 10}}),
        ["by_personality.ambivert", "extrovert", "introvert"],
    ),
    "by_personality unknown field": (
        lambda d: set_path(d, ("by_personality",), {"introvert": {"speed": 1}}),
        ["by_personality.introvert", "'speed'"],
    ),
    "by_personality value out of range": (
        lambda d: set_path(d, ("by_personality",), {"introvert": {"sensitivity": {"speed": 1.5}}}),
        ["by_personality.introvert.sensitivity.speed", "outside"],
    ),
    "infinite choice value": (
        lambda d: set_path(d, ("patient", "preferred", "distance"), {"choice": {"inf": 1}}),
        ["patient.preferred.distance", "inf", "finite"],
    ),
    "NaN choice value": (
        lambda d: set_path(d, ("patient", "extraversion"), {"choice": {"nan": 1}}),
        ["patient.extraversion", "nan", "finite"],
    ),
    "integer too large for a float": (
        lambda d: set_path(d, ("patient", "fatigue"), 10**400),
        ["patient.fatigue", "too large"],
    ),
    "by_personality extraversion": (
        lambda d: set_path(d, ("by_personality",), {"introvert": {"extraversion": 3}}),
        ["by_personality.introvert.extraversion", "cannot depend"],
    ),
    "by_personality not an object": (
        lambda d: set_path(d, ("by_personality",), ["introvert"]),
        ["by_personality"],
    ),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_cohort_file_names_the_field(case, tmp_path):
    change, expected = MALFORMED[case]
    path = tmp_path / "cohort.json"
    path.write_text(json.dumps(change(valid())))
    with pytest.raises(CohortError) as caught:
        load_cohort_file(path)
    message = str(caught.value)
    for part in expected:
        assert part in message, (part, message)
    # the message says which file it is about
    assert str(path) in message


def test_the_unchanged_base_cohort_is_valid():
    # guards the malformed cases: each fails because of its one change
    assert Cohort.from_json(valid()).name == "test"


def test_cohort_that_is_not_an_object_is_refused():
    with pytest.raises(CohortError, match="JSON object"):
        Cohort.from_json([VALID])


def test_missing_cohort_file(tmp_path):
    path = tmp_path / "missing.json"
    with pytest.raises(CohortError, match="does not exist") as caught:
        load_cohort_file(path)
    assert str(path) in str(caught.value)


@pytest.mark.parametrize("text", ["{not json", "", '{"name": "x",}'])
def test_cohort_file_that_is_not_json(tmp_path, text):
    path = tmp_path / "cohort.json"
    path.write_text(text)
    with pytest.raises(CohortError, match="not valid JSON") as caught:
        load_cohort_file(path)
    assert str(path) in str(caught.value)


def test_cohort_file_that_is_a_directory(tmp_path):
    with pytest.raises(CohortError, match="cannot read"):
        load_cohort_file(tmp_path)


def test_cohort_file_that_is_not_text(tmp_path):
    path = tmp_path / "cohort.json"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CohortError, match="cannot read"):
        load_cohort_file(path)


def test_nan_and_infinity_are_not_numbers():
    for bad in (math.nan, math.inf):
        data = set_path(valid(), ("patient", "rate"), bad)
        with pytest.raises(CohortError, match=r"patient\.rate"):
            Cohort.from_json(data)


@pytest.mark.parametrize(
    ("change", "protocol", "expected"),
    [
        (
            ("patient", "preferred", "style", {"choice": {"1": 0.5, "5": 0.5}}),
            "tapus-exp1",
            ["patient.preferred.style", "level 5 is outside 1..4", "tapus-exp1"],
        ),
        (
            ("patient", "preferred", "distance", {"uniform": [1, 3]}),
            "tapus-exp1",
            ["patient.preferred.distance", "cannot be uniform"],
        ),
        (
            ("patient", "preferred", "speed", 2.5),
            "tapus-exp2",
            ["patient.preferred.speed", "not a whole number"],
        ),
    ],
)
def test_preferences_are_checked_against_the_protocol(change, protocol, expected):
    *path, value = change
    cohort = Cohort.from_json(set_path(valid(), tuple(path), value), source="c.json")
    with pytest.raises(CohortError) as caught:
        cohort.check_protocol(PROTOCOLS[protocol])
    for part in expected:
        assert part in str(caught.value), (part, str(caught.value))


def test_a_protocol_parameter_the_cohort_does_not_give_is_named():
    data = delete_path(valid(), ("patient", "preferred", "voice"))
    cohort = Cohort.from_json(data, source="c.json")
    cohort.check_protocol(PROTOCOLS["tapus-exp1"])  # exp1 has no voice
    with pytest.raises(CohortError, match="has no 'voice', which protocol tapus-exp2 needs"):
        cohort.check_protocol(PROTOCOLS["tapus-exp2"])


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_cohorts_fit_every_protocol(name):
    for protocol in EXERCISE_PROTOCOLS:
        builtin_cohort(name).check_protocol(PROTOCOLS[protocol])


def test_tapus2008_patients_all_prefer_a_personal_space_distance():
    # Tapus 2008, Sec. V-B: both personalities chose a distance in personal, not social space.
    cohort = builtin_cohort("tapus2008")
    for k in range(300):
        patient = cohort.sample(generator(k))
        space = TAPUS_EXP1.space(patient.personality)
        level = int(patient.preferred["distance"])
        assert space["distance"].values[level - 1] <= 1.2


def test_thompsons_sensitivity_grid_spans_every_builtin_cohort():
    for name in BUILTIN:
        cohort = builtin_cohort(name)
        for spec in cohort.patient["sensitivity"].values():
            values = spec["uniform"] if isinstance(spec, dict) else [spec]
            assert all(min(SENSITIVITIES) <= v <= max(SENSITIVITIES) for v in values)
    # tapus2008's own values lie on the grid (0.4 was missing before).
    tapus = builtin_cohort("tapus2008").patient["sensitivity"]
    assert set(tapus.values()) <= set(SENSITIVITIES)

"""Parameter spaces: validation with clear messages, rounding, JSON."""

import pytest

from app.adaptation.errors import AdaptationError
from app.adaptation.space import (
    MAX_BINS,
    ContinuousParameter,
    OrdinalParameter,
    Space,
    display,
    parameter_from_json,
    round_half_up,
)


def distance(**kw):
    args = {"name": "distance", "title": "Distance", "labels": ("near", "mid", "far")}
    return OrdinalParameter(**{**args, **kw})


def test_rounding_is_half_up_not_half_even():
    assert [round_half_up(x) for x in (0.5, 1.5, 2.5, 2.49)] == [1, 2, 3, 2]


def test_realise_rounds_and_clips_to_a_level():
    p = distance()
    assert [p.realise(x) for x in (-3, 1.49, 1.5, 2.6, 9)] == [1, 1, 2, 3, 3]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"labels": ("only",)}, "at least 2 levels"),
        ({"labels": ("a", "a")}, "repeated level labels"),
        ({"labels": ("a", " ")}, "empty level label"),
        ({"values": (1.0, 2.0)}, "3 labels but 2 values"),
        ({"initial": 4}, "outside 1..3"),
        ({"initial": 1.5}, "must be an integer"),
        ({"step": 0}, "whole number of levels"),
        ({"step": 3}, "not smaller"),
        ({"name": "Distance!"}, "lowercase"),
    ],
)
def test_invalid_ordinal_parameters_say_what_is_wrong(kwargs, message):
    with pytest.raises(AdaptationError, match=message):
        distance(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"low": 1.0, "high": 1.0}, "low must be below high"),
        ({"step": 0.0}, "step must be positive"),
        ({"step": 5.0}, "smaller than the range"),
        ({"initial": 3.0}, "outside"),
        ({"high": float("inf")}, "finite"),
        ({"low": "0"}, "must be a number"),
    ],
)
def test_invalid_continuous_parameters_say_what_is_wrong(kwargs, message):
    args = {"name": "gaze", "title": "Gaze", "low": 0.0, "high": 1.0, "step": 0.1, "initial": 0.5}
    with pytest.raises(AdaptationError, match=message):
        ContinuousParameter(**{**args, **kwargs})


def test_space_checks_behaviours():
    space = Space((distance(), distance(name="speed")))
    assert space.check([2, 3]) == (2, 3)
    assert space.check({"distance": 1, "speed": 2}) == (1, 2)
    with pytest.raises(AdaptationError, match=r"outside 1\.\.3"):
        space.check([2, 4])
    with pytest.raises(AdaptationError, match="not a whole number"):
        space.check([2, 1.5])
    with pytest.raises(AdaptationError, match="unknown parameters"):
        space.check({"distance": 1, "speed": 2, "gaze": 1})
    with pytest.raises(AdaptationError, match="missing parameters"):
        space.check({"distance": 1})
    with pytest.raises(AdaptationError, match="needs 2 values"):
        space.check([1])
    with pytest.raises(AdaptationError, match="repeated parameter names"):
        Space((distance(), distance()))
    with pytest.raises(AdaptationError, match="at least one parameter"):
        Space(())


def test_describe_gives_level_label_value_and_unit():
    p = distance(values=(0.7, 1.2, 1.7), unit="m")
    assert p.describe(2) == {
        "name": "distance",
        "level": 2,
        "label": "mid",
        "value": 1.2,
        "unit": "m",
    }


def test_json_round_trip_and_bad_kind():
    space = Space(
        (
            distance(values=(0.7, 1.2, 1.7), unit="m", ordered=False),
            ContinuousParameter("gaze", "Gaze", low=0.0, high=1.0, step=0.1, initial=0.7),
        )
    )
    assert Space.from_json(space.to_json()) == space
    with pytest.raises(AdaptationError, match="'ordinal' or 'continuous'"):
        parameter_from_json({"kind": "fuzzy", "name": "x"})
    with pytest.raises(AdaptationError, match="parameter 'x'"):
        parameter_from_json({"kind": "ordinal", "name": "x", "colour": "red"})


# --- how a parameter shows itself ---------------------------------------------------------


def test_a_continuous_parameter_formats_bins_and_enters_in_its_unit():
    p = ContinuousParameter("personal_distance", "Personal", 0.35, 1.55, 0.15, 0.8, "m")
    assert p.format(0.8) == "0.80 m" and p.format(1.2345) == "1.23 m"
    bins = p.bins()
    assert [b.key for b in bins] == ["0.35", "0.50", "0.65", "0.80", "0.95", "1.10", "1.25", "1.40"]
    assert bins[0].label == "0.35\u20130.50 m" and bins[-1].high == 1.55
    # A value on an edge belongs to the bin above it; the upper bound to the last bin.
    assert p.bin_key(0.35) == "0.35" and p.bin_key(0.4999) == "0.35" and p.bin_key(0.5) == "0.50"
    assert p.bin_key(1.55) == "1.40"
    entry = p.entry()
    assert (entry["input"], entry["min"], entry["max"], entry["step"]) == (
        "number",
        0.35,
        1.55,
        0.01,
    )
    ticks = p.axis()["ticks"]
    assert ticks[0]["label"] == "0.35 m" and all(0.35 <= t["value"] <= 1.55 for t in ticks)
    assert p.recorded_as()[:2] == ("number", "m")


def test_a_wide_continuous_range_has_at_most_max_bins_bins():
    p = ContinuousParameter("x", "X", 0.0, 100.0, 0.5, 1.0)
    bins = p.bins()
    assert len(bins) <= MAX_BINS and bins[0].low == 0.0 and bins[-1].high == 100.0
    assert sum(b.high - b.low for b in bins) == pytest.approx(100.0)


def test_an_ordinal_parameter_shows_itself_by_the_same_methods():
    p = OrdinalParameter("speed", "Speed", ("slow", "fast"), values=(0.1, 0.2), unit="m/s")
    assert p.format(2) == "fast"
    assert [(b.key, b.label) for b in p.bins()] == [("1", "slow"), ("2", "fast")]
    assert p.bin_key(2) == "2"
    assert [c["label"] for c in p.entry()["choices"]] == ["slow", "fast"]
    shown = display(p)
    assert shown["trace"] == "steps" and shown["labels"] == ["slow", "fast"]
    assert [t["value"] for t in shown["axis"]["ticks"]] == [1, 2]

"""Personality intake: EPI scale scores and IPIP extraversion questionnaires, scored by hand."""

import json
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.intake.instruments import (
    INSTRUMENTS,
    Instrument,
    IntakeError,
    IntakeResult,
    Item,
    score_epi,
    score_intake,
    score_ipip,
)

TEN = "ipip-big5-extraversion-10"
MINI = "mini-ipip-extraversion"
EPI_OK = {"E": 15, "N": 10, "L": 2}


def raises(message):
    return pytest.raises(IntakeError, match=re.escape(message))


# --- the instruments -------------------------------------------------------------------------


def test_registry_holds_the_three_instruments():
    assert list(INSTRUMENTS) == ["epi", TEN, MINI]
    assert all(isinstance(i, Instrument) for i in INSTRUMENTS.values())
    assert INSTRUMENTS["epi"].kind == "scale-scores"
    assert INSTRUMENTS["epi"].items == ()
    assert INSTRUMENTS[TEN].kind == INSTRUMENTS[MINI].kind == "questionnaire"


def test_ten_item_scale_is_interleaved_plus_minus():
    items = INSTRUMENTS[TEN].items
    assert [i.number for i in items] == list(range(1, 11))
    assert [i.keyed for i in items] == ["+", "-"] * 5
    assert [i.text for i in items] == [
        "Am the life of the party.",
        "Don't talk a lot.",
        "Feel comfortable around people.",
        "Keep in the background.",
        "Start conversations.",
        "Have little to say.",
        "Talk to a lot of different people at parties.",
        "Don't like to draw attention to myself.",
        "Don't mind being the center of attention.",
        "Am quiet around strangers.",
    ]
    assert (INSTRUMENTS[TEN].minimum, INSTRUMENTS[TEN].maximum) == (10, 50)
    assert INSTRUMENTS[TEN].midpoint == 30


def test_mini_ipip_items():
    items = INSTRUMENTS[MINI].items
    assert [(i.text, i.keyed) for i in items] == [
        ("Am the life of the party.", "+"),
        ("Don't talk a lot.", "-"),
        ("Talk to a lot of different people at parties.", "+"),
        ("Keep in the background.", "-"),
    ]
    assert (INSTRUMENTS[MINI].minimum, INSTRUMENTS[MINI].maximum) == (4, 20)
    assert INSTRUMENTS[MINI].midpoint == 12


def test_response_labels_and_texts():
    for name in (TEN, MINI):
        instrument = INSTRUMENTS[name]
        assert instrument.response_labels == (
            "Very inaccurate",
            "Moderately inaccurate",
            "Neither accurate nor inaccurate",
            "Moderately accurate",
            "Very accurate",
        )
        assert instrument.instructions.startswith("Describe yourself as you generally are now")
        assert any("research instrument" in c for c in instrument.caveats)
        assert any("not a diagnosis" in c for c in instrument.caveats)
    assert "Goldberg" in INSTRUMENTS[TEN].citation
    assert "Donnellan" in INSTRUMENTS[MINI].citation
    epi = INSTRUMENTS["epi"]
    assert "Eysenck" in epi.citation and "1964" in epi.citation
    assert any("©" in c for c in epi.caveats)
    assert any("Lie" in c for c in epi.caveats)


@pytest.mark.parametrize("name", [TEN, MINI])
def test_questionnaire_to_json_has_items_in_order(name):
    instrument = INSTRUMENTS[name]
    data = json.loads(json.dumps(instrument.to_json()))
    assert data == instrument.to_json()
    assert data["name"] == name
    assert data["kind"] == "questionnaire"
    assert [i["number"] for i in data["items"]] == list(range(1, len(instrument.items) + 1))
    assert [i["text"] for i in data["items"]] == [i.text for i in instrument.items]
    assert [i["keyed"] for i in data["items"]] == [i.keyed for i in instrument.items]
    assert [r["value"] for r in data["responses"]] == [1, 2, 3, 4, 5]
    assert data["responses"][0]["label"] == "Very inaccurate"
    assert data["responses"][4]["label"] == "Very accurate"
    for key in ("version", "title", "citation", "instructions", "caveats", "midpoint"):
        assert data[key]
    assert data["default_threshold"] == instrument.midpoint


def test_epi_to_json_lists_its_scales():
    data = json.loads(json.dumps(INSTRUMENTS["epi"].to_json()))
    assert data["kind"] == "scale-scores"
    assert data["items"] == [] and data["responses"] == []
    assert [(s["key"], s["minimum"], s["maximum"]) for s in data["scales"]] == [
        ("E", 0, 24),
        ("N", 0, 24),
        ("L", 0, 9),
    ]


def test_item_keying_is_checked():
    with raises("item 1 must be keyed '+' or '-', not 'R'"):
        Item(1, "Am the life of the party.", "R")


# --- IPIP scoring ----------------------------------------------------------------------------


def test_all_fives_on_ten_items_is_thirty():
    # Five "+" items score 5 each, five "-" items score 6 - 5 = 1 each: 25 + 5 = 30.
    result = score_ipip(TEN, [5] * 10)
    assert result.scores == {"extraversion": 30}
    assert result.extraversion == 30.0
    assert result.personality == "extrovert"  # exactly at the midpoint


def test_all_ones_on_ten_items_is_thirty_too():
    # Five "+" items score 1, five "-" items score 6 - 1 = 5: 5 + 25 = 30.
    assert score_ipip(TEN, [1] * 10).extraversion == 30


def test_mixed_answers_worked_by_hand():
    # Answers 5,1,4,2,3,3,4,2,5,1 on items keyed +,-,+,-,...:
    # "+" items (1,3,5,7,9) answered 5,4,3,4,5 -> 21;
    # "-" items (2,4,6,8,10) answered 1,2,3,2,1 -> 6-a = 5,4,3,4,5 -> 21; total 42.
    result = score_ipip(TEN, [5, 1, 4, 2, 3, 3, 4, 2, 5, 1])
    assert result.scores == {"extraversion": 42}
    assert result.personality == "extrovert"
    assert result.answers == [5, 1, 4, 2, 3, 3, 4, 2, 5, 1]
    assert result.flags == []


def test_mixed_introvert_worked_by_hand():
    # "+" answered 2,1,3,2,1 -> 9; "-" answered 4,5,3,4,5 -> 2,1,3,2,1 -> 9; total 18 < 30.
    result = score_ipip(TEN, [2, 4, 1, 5, 3, 3, 2, 4, 1, 5])
    assert result.extraversion == 18
    assert result.personality == "introvert"


def test_extremes():
    assert score_ipip(TEN, [5, 1] * 5).extraversion == 50
    assert score_ipip(TEN, [1, 5] * 5).extraversion == 10
    assert score_ipip(MINI, [5, 1, 5, 1]).extraversion == 20
    assert score_ipip(MINI, [1, 5, 1, 5]).extraversion == 4


def test_reverse_keying_on_a_single_item():
    # Only item 2 ("Don't talk a lot.", "-") moves: answering 1 scores 5, answering 5 scores 1.
    base = [3] * 4
    low = score_ipip(MINI, [3, 1, 3, 3]).extraversion
    high = score_ipip(MINI, [3, 5, 3, 3]).extraversion
    assert score_ipip(MINI, base).extraversion == 12
    assert (low, high) == (14, 10)


def test_mini_ipip_worked_by_hand():
    # "+" items 4 and 3 -> 7; "-" items 2 and 3 -> 4 and 3 -> 7; total 14 >= 12.
    result = score_ipip(MINI, [4, 2, 3, 3])
    assert result.extraversion == 14
    assert result.threshold == 12
    assert result.personality == "extrovert"


def test_midpoint_rule():
    assert score_ipip(MINI, [3, 3, 3, 3]).personality == "extrovert"  # 12, the midpoint
    assert score_ipip(MINI, [2, 3, 3, 3]).personality == "introvert"  # 11
    assert score_ipip(TEN, [3] * 10).personality == "extrovert"  # 30
    assert score_ipip(TEN, [2] + [3] * 9).personality == "introvert"  # 29


def test_custom_ipip_threshold():
    result = score_ipip(TEN, [5, 1, 4, 2, 3, 3, 4, 2, 5, 1], threshold=43)  # score 42
    assert result.threshold == 43.0
    assert result.personality == "introvert"
    assert score_ipip(TEN, [3] * 10, threshold=29.5).personality == "extrovert"
    assert score_ipip(MINI, [3] * 4, threshold=20).personality == "introvert"
    assert score_ipip(MINI, [5, 1, 5, 1], threshold=20).personality == "extrovert"


def test_whole_float_answers_are_accepted():
    assert score_ipip(MINI, [4.0, 2, 3, 3]).answers == [4, 2, 3, 3]


def test_ipip_result_to_json():
    result = score_ipip(MINI, [4, 2, 3, 3])
    data = result.to_json()
    assert json.loads(json.dumps(data)) == data
    assert data == {
        "instrument": MINI,
        "version": INSTRUMENTS[MINI].version,
        "scores": {"extraversion": 14},
        "extraversion": 14.0,
        "threshold": 12.0,
        "personality": "extrovert",
        "flags": [],
        "answers": [4, 2, 3, 3],
    }
    assert isinstance(result, IntakeResult)


# --- EPI scoring -----------------------------------------------------------------------------


def test_epi_split_at_twelve():
    assert score_epi({"E": 12, "N": 5, "L": 1}).personality == "extrovert"
    assert score_epi({"E": 11, "N": 5, "L": 1}).personality == "introvert"


def test_epi_result():
    result = score_epi(EPI_OK)
    assert result.instrument == "epi"
    assert result.scores == {"E": 15, "N": 10, "L": 2}
    assert result.extraversion == 15.0
    assert result.threshold == 12.0
    assert result.answers is None
    assert result.flags == []
    data = result.to_json()
    assert json.loads(json.dumps(data)) == data
    assert data["answers"] is None


def test_epi_custom_threshold():
    assert score_epi({"E": 12, "N": 0, "L": 0}, threshold=13).personality == "introvert"
    assert score_epi({"E": 10, "N": 0, "L": 0}, threshold=10).personality == "extrovert"
    assert score_epi({"E": 0, "N": 0, "L": 0}, threshold=0).personality == "extrovert"


def test_epi_bounds_are_accepted():
    assert score_epi({"E": 24, "N": 24, "L": 9}).scores == {"E": 24, "N": 24, "L": 9}
    assert score_epi({"E": 0, "N": 0, "L": 0}).scores == {"E": 0, "N": 0, "L": 0}


def test_lie_score_of_five_is_flagged():
    result = score_epi({"E": 15, "N": 10, "L": 5})
    assert [f["code"] for f in result.flags] == ["lie_scale_high"]
    message = result.flags[0]["message"]
    assert "faking good" in message and "with care" in message
    assert result.personality == "extrovert"  # the flag warns, it does not change the split
    assert json.loads(json.dumps(result.to_json()))["flags"] == result.flags


def test_lie_score_of_four_is_not_flagged():
    assert score_epi({"E": 15, "N": 10, "L": 4}).flags == []


def test_lie_score_of_nine_is_flagged():
    assert score_epi({"E": 15, "N": 10, "L": 9}).flags[0]["code"] == "lie_scale_high"


# --- the dispatcher --------------------------------------------------------------------------


def test_score_intake_dispatches():
    assert score_intake("epi", scores=EPI_OK) == score_epi(EPI_OK)
    assert score_intake("epi", scores=EPI_OK, threshold=16).personality == "introvert"
    assert score_intake(MINI, answers=[4, 2, 3, 3]) == score_ipip(MINI, [4, 2, 3, 3])
    assert score_intake(TEN, answers=[3] * 10, threshold=31).personality == "introvert"


# --- errors ----------------------------------------------------------------------------------


def test_unknown_instrument_lists_the_known_ones():
    message = "unknown instrument 'neo-pi'; choose one of: epi, " + f"{TEN}, {MINI}"
    with raises(message):
        score_intake("neo-pi", answers=[1])
    with raises(message):
        score_ipip("neo-pi", [1])


def test_epi_missing_scale():
    with raises("epi scores are missing N, L"):
        score_epi({"E": 12})


def test_epi_unknown_scale():
    with raises("unknown epi scale 'P'; the scales are E, N, L"):
        score_epi({"E": 12, "N": 3, "L": 1, "P": 4})


def test_epi_scores_must_be_a_mapping():
    with raises("epi scores must be a mapping of E, N and L, not [12, 3, 1]"):
        score_epi([12, 3, 1])


@pytest.mark.parametrize(
    ("value", "shown"), [(12.5, "12.5"), ("12", "'12'"), (True, "True"), (None, "None")]
)
def test_epi_score_must_be_a_whole_number(value, shown):
    with raises(f"E must be a whole number, not {shown}"):
        score_epi({"E": value, "N": 3, "L": 1})


@pytest.mark.parametrize(
    ("scores", "message"),
    [
        ({"E": 25, "N": 3, "L": 1}, "E must be 0-24, not 25"),
        ({"E": -1, "N": 3, "L": 1}, "E must be 0-24, not -1"),
        ({"E": 12, "N": 30, "L": 1}, "N must be 0-24, not 30"),
        ({"E": 12, "N": 3, "L": 10}, "L must be 0-9, not 10"),
    ],
)
def test_epi_score_out_of_range(scores, message):
    with raises(message):
        score_epi(scores)


def test_ipip_wrong_number_of_answers():
    with raises(f"{MINI} has 4 items; got 5 answers"):
        score_ipip(MINI, [3] * 5)
    with raises(f"{TEN} has 10 items; got 4 answers"):
        score_ipip(TEN, [3] * 4)


def test_ipip_answer_out_of_range_names_the_item():
    with raises("answer to item 3 ('Feel comfortable around people.') must be 1-5, not 6"):
        score_ipip(TEN, [3, 3, 6, 3, 3, 3, 3, 3, 3, 3])
    with raises('answer to item 2 ("Don\'t talk a lot.") must be 1-5, not 0'):
        score_ipip(MINI, [3, 0, 3, 3])


@pytest.mark.parametrize(("value", "shown"), [(2.5, "2.5"), (False, "False"), ("3", "'3'")])
def test_ipip_answer_must_be_a_whole_number(value, shown):
    with raises(
        f"answer to item 1 ('Am the life of the party.') must be a whole number, not {shown}"
    ):
        score_ipip(MINI, [value, 3, 3, 3])


def test_ipip_answers_must_be_a_list():
    with raises(f"{MINI} answers must be a list of numbers, not '3333'"):
        score_ipip(MINI, "3333")


def test_answers_given_to_epi():
    with raises("epi takes scale scores (E, N, L), not answers"):
        score_intake("epi", answers=[3, 3, 3, 3])
    with raises("epi takes scale scores, not answers"):
        score_ipip("epi", [3, 3, 3, 3])


def test_scores_given_to_ipip():
    with raises(f"{MINI} takes answers to its 4 items, not scale scores"):
        score_intake(MINI, scores=EPI_OK)


def test_nothing_given():
    with raises("epi needs scale scores E, N and L"):
        score_intake("epi")
    with raises(f"{TEN} needs answers to its 10 items"):
        score_intake(TEN)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: score_epi(EPI_OK, threshold=25), "epi threshold must be 0-24, not 25"),
        (lambda: score_epi(EPI_OK, threshold=-1), "epi threshold must be 0-24, not -1"),
        (lambda: score_ipip(TEN, [3] * 10, threshold=9), f"{TEN} threshold must be 10-50, not 9"),
        (lambda: score_ipip(MINI, [3] * 4, threshold=20.5), f"{MINI} threshold must be 4-20"),
        (lambda: score_ipip(MINI, [3] * 4, threshold=float("nan")), f"{MINI} threshold must be"),
        (lambda: score_intake(MINI, answers=[3] * 4, threshold=3), f"{MINI} threshold must be"),
        (lambda: score_ipip(MINI, [3] * 4, threshold=True), "threshold must be a number"),
        (lambda: score_ipip(MINI, [3] * 4, threshold="12"), "threshold must be a number"),
    ],
)
def test_threshold_outside_the_scale(call, message):
    with raises(message):
        call()


def test_intake_error_is_a_value_error():
    assert issubclass(IntakeError, ValueError)


# --- properties ------------------------------------------------------------------------------


def answers_for(name):
    n = len(INSTRUMENTS[name].items)
    return st.lists(st.integers(1, 5), min_size=n, max_size=n)


@given(
    st.sampled_from([TEN, MINI]).flatmap(lambda name: st.tuples(st.just(name), answers_for(name)))
)
def test_ipip_sum_in_range_and_mirrors_when_reversed(case):
    name, answers = case
    instrument = INSTRUMENTS[name]
    score = score_ipip(name, answers).extraversion
    mirrored = score_ipip(name, [6 - a for a in answers]).extraversion
    assert instrument.minimum <= score <= instrument.maximum
    # Reversing every answer reflects the score about the midpoint.
    assert score + mirrored == 2 * instrument.midpoint
    assert score - instrument.midpoint == instrument.midpoint - mirrored


@given(
    st.integers(0, 24),
    st.integers(0, 24),
    st.integers(0, 9),
    st.integers(0, 24),
)
def test_epi_split_and_flag_follow_the_rules(e, n, lie, threshold):
    result = score_epi({"E": e, "N": n, "L": lie}, threshold=threshold)
    assert result.personality == ("extrovert" if e >= threshold else "introvert")
    assert bool(result.flags) == (lie >= 5)

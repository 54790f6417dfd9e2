"""The Tapus 2008 protocols carry the paper's tables."""

import pytest

from app.adaptation.errors import AdaptationError, UnknownNameError
from app.adaptation.protocol import Protocol
from app.adaptation.protocols import get_protocol
from app.adaptation.space import OrdinalParameter, Space


def levels(protocol, personality, name):
    p = get_protocol(protocol).space(personality)[name]
    return p.labels, p.values


def test_experiment_1_tables_ii_and_iii():
    assert levels("tapus-exp1", "extrovert", "style")[0] == (
        "Coach-like",
        "Very challenging",
        "Stimulating",
        "Encouragement-based",
    )
    assert levels("tapus-exp1", "introvert", "style")[0] == (
        "Supportive",
        "Educative",
        "Comforting",
        "Nurturing",
    )
    assert levels("tapus-exp1", "extrovert", "distance")[1] == (0.7, 1.2, 1.7)
    assert levels("tapus-exp1", "introvert", "distance")[1] == (1.2, 1.7, 2.2)
    assert levels("tapus-exp1", "extrovert", "speed")[1] == (0.1, 0.2, 0.3)
    assert levels("tapus-exp1", "introvert", "speed")[1] == (0.1, 0.15, 0.2)


@pytest.mark.parametrize("name", ["tapus-exp1", "tapus-exp2"])
@pytest.mark.parametrize("personality", ["extrovert", "introvert"])
def test_every_tapus_protocol_starts_at_id_1_with_one_level_steps(name, personality):
    space = get_protocol(name).space(personality)
    assert space.initial() == (1,) * len(space)
    assert all(p.step == 1 for p in space.parameters)


def test_experiment_2_table_iv_voices_and_scenarios():
    labels, _ = levels("tapus-exp2", "extrovert", "voice")
    assert labels == (
        "Female with accent",
        "Male with accent",
        "Male without accent",
        "Female without accent",
    )
    exp2 = get_protocol("tapus-exp2")
    challenge = exp2.script_lines("extrovert", (2, 1, 1))
    nurturing = exp2.script_lines("introvert", (2, 1, 1))
    assert challenge != nurturing
    assert exp2.script_lines("extrovert", (4, 3, 3)) == challenge  # same script, any voice


def test_every_style_has_its_own_lines():
    exp1 = get_protocol("tapus-exp1")
    for personality in ("extrovert", "introvert"):
        seen = set()
        for level in (1, 2, 3, 4):
            lines = exp1.script_lines(personality, (level, 1, 1))
            assert len(lines) >= 3
            seen.add(lines)
        assert len(seen) == 4


def test_unknown_names_list_the_choices():
    with pytest.raises(UnknownNameError, match=r"unknown protocol 'tapus-exp3'.*tapus-exp1"):
        get_protocol("tapus-exp3")
    with pytest.raises(AdaptationError, match="personality must be one of"):
        get_protocol("tapus-exp1").space("ambivert")


def test_a_protocol_must_script_every_style():
    style = OrdinalParameter(name="style", title="Style", labels=("a", "b"))
    space = Space((style,))
    with pytest.raises(AdaptationError, match="no script for \\['b'\\]"):
        Protocol(
            name="bad",
            title="bad",
            citation="",
            spaces={"extrovert": space, "introvert": space},
            scripts={"extrovert": {"a": ("x",)}, "introvert": {"a": ("x",), "b": ("y",)}},
            script_parameter="style",
        )

"""The Tapus 2008 protocols carry the paper's tables; registration refuses unsound protocols."""

import dataclasses

import pytest

from app.adaptation.checks import check_protocol
from app.adaptation.errors import AdaptationError, UnknownNameError
from app.adaptation.protocol import Protocol
from app.adaptation.protocols import PROTOCOLS, get_protocol, register_protocol
from app.adaptation.space import OrdinalParameter, Space
from app.adaptation.tapus import TAPUS_EXP1, TAPUS_EXP2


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


@pytest.mark.parametrize("protocol", [TAPUS_EXP1, TAPUS_EXP2], ids=lambda p: p.name)
def test_the_tapus_protocols_are_sound_and_registered(protocol):
    assert check_protocol(protocol) == protocol.name
    assert get_protocol(protocol.name) is protocol


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"name": "Tapus_exp9"}, "protocol name 'Tapus_exp9' must be lowercase"),
        ({"name": "tapus-exp1"}, "'tapus-exp1' is already registered"),
        ({"title": " "}, "needs a title"),
        ({"window_seconds": 0}, "window_seconds must be a positive number"),
        ({"session_minutes": 0.25}, "a window is longer than the session"),
        ({"gate": "sometimes"}, "gate must be one of off, fixed, auto"),
        ({"learner_defaults": {"sgd": {}}}, "unknown learner 'sgd'"),
        ({"learner_defaults": {"pgrl": {"k": 3}}}, "learner 'pgrl' has no option 'k'"),
        ({"schedule": "hug"}, "schedule must be a function"),
    ],
)
def test_registration_refuses_an_unsound_protocol_and_keeps_the_registry(change, message):
    protocol = dataclasses.replace(TAPUS_EXP1, **{"name": "tapus-exp9", **change})
    before = dict(PROTOCOLS)
    with pytest.raises(AdaptationError, match=message):
        register_protocol(protocol)
    assert dict(PROTOCOLS) == before


def test_every_personality_needs_the_same_parameters():
    exp1, exp2 = TAPUS_EXP1, TAPUS_EXP2
    mixed = dataclasses.replace(
        exp2,
        name="mixed",
        spaces={"extrovert": exp2.space("extrovert"), "introvert": exp1.space("introvert")},
        scripts={"extrovert": exp2.scripts["extrovert"], "introvert": exp2.scripts["introvert"]},
    )
    with pytest.raises(AdaptationError, match="the same parameters, by name and kind"):
        check_protocol(mixed)


def test_a_protocols_learner_defaults_must_make_a_working_learner():
    continuous = dataclasses.replace(
        get_protocol("mitsunaga-proxemics"),
        name="proxemics-thompson",
        learner_defaults={"thompson": {}},
    )
    with pytest.raises(AdaptationError, match="thompson"):
        check_protocol(continuous)


def test_script_lines_must_be_text():
    scripts = {"extrovert": {"*": ("Well done!", 3)}, "introvert": TAPUS_EXP2.scripts["introvert"]}
    with pytest.raises(AdaptationError, match="the extrovert script lines must be text"):
        check_protocol(dataclasses.replace(TAPUS_EXP2, name="numbers", scripts=scripts))

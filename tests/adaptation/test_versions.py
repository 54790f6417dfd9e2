"""Learners carry a version, declare their own session options and priors."""

from __future__ import annotations

import json
from types import MappingProxyType

import numpy as np
import pytest

from app.adaptation.errors import AdaptationError
from app.adaptation.learners import (
    LEARNERS,
    OLD_LEARNERS,
    learner_class,
    learner_from_json,
    make_learner,
    register_old_learner,
    session_option_learners,
)
from app.adaptation.learners.base import check_learner_class
from app.adaptation.learners.thompson import Thompson, ThompsonV2, ThompsonV3, ThompsonV4
from app.adaptation.learners.thompson_v1 import ThompsonV1
from app.adaptation.rng import generator
from app.adaptation.tapus import TAPUS_EXP1
from app.sessions.schemas import SessionSettingsIn

SPACE = TAPUS_EXP1.space("extrovert")


def test_the_old_thompson_is_hidden_but_replays_by_version():
    assert LEARNERS["thompson"] is Thompson and Thompson.version == 5
    old = {1: ThompsonV1, 2: ThompsonV2, 3: ThompsonV3, 4: ThompsonV4}
    for version, cls in old.items():
        assert OLD_LEARNERS[("thompson", version)] is cls
        assert learner_class("thompson", version) is cls
    assert not set(old.values()) & set(LEARNERS.values())
    assert learner_class("thompson") is learner_class("thompson", 5) is Thompson
    with pytest.raises(AdaptationError, match="no version 7"):
        learner_class("thompson", 7)


def test_a_state_says_its_version_and_restores_with_that_learner():
    new = make_learner("thompson", SPACE, generator(1))
    old = make_learner("thompson", SPACE, generator(1), 1)
    assert new.to_json()["version"] == 5
    assert "version" not in old.to_json()  # as version 1 wrote it, before versions
    assert isinstance(learner_from_json(SPACE, old.to_json()), ThompsonV1)
    assert isinstance(learner_from_json(SPACE, new.to_json()), Thompson)
    with pytest.raises(AdaptationError, match="version 1, not 5"):
        Thompson.from_json(SPACE, old.to_json())
    assert "version" not in make_learner("pgrl", SPACE, generator(1)).to_json()


def test_an_old_version_must_be_older_and_registered_once():
    with pytest.raises(AdaptationError, match="not an earlier"):
        register_old_learner(ThompsonV1)
    with pytest.raises(AdaptationError, match="not an earlier"):
        register_old_learner(Thompson)


def test_an_old_session_prior_feeds_the_new_learner():
    old = ThompsonV1(SPACE, generator(3))
    for reward in (12, 9, 14, 11):
        old.ask()
        old.tell(reward)
    options = Thompson.patient_options(SPACE, old.learnt())
    assert options["prior"]["rate"] == pytest.approx(old.base_mean)
    learner = Thompson(SPACE, np.random.default_rng(0), **options)
    assert learner.ask() == old.best()


class Gentle(Thompson):
    """A learner whose session option is not one of its options."""

    name = "gentle-thompson"
    session_options = MappingProxyType({"careful": {"type": "boolean", "description": "take care"}})


def test_session_options_are_checked_when_a_learner_registers():
    with pytest.raises(AdaptationError, match="'careful' is not one of its options"):
        check_learner_class(Gentle)
    Gentle.session_options = MappingProxyType({"gentle": {"type": "string", "description": "x"}})
    with pytest.raises(AdaptationError, match="type must be one of"):
        check_learner_class(Gentle)
    Gentle.session_options = MappingProxyType({"gentle": {"type": "boolean"}})
    with pytest.raises(AdaptationError, match="needs a description"):
        check_learner_class(Gentle)


def test_the_settings_fields_come_from_the_learners_session_options():
    assert session_option_learners() == {
        "perturbations": ["pgrl"],
        "eta": ["pgrl"],
        "gentle": ["thompson"],
    }
    fields = SessionSettingsIn.model_json_schema()["properties"]
    assert fields["perturbations"]["description"] == "pgrl only: trials per iteration (default 3)"
    assert fields["perturbations"]["anyOf"][0] == {"maximum": 20, "minimum": 1, "type": "integer"}
    assert fields["eta"]["anyOf"][0] == {"exclusiveMinimum": 0.0, "maximum": 10.0, "type": "number"}
    assert fields["gentle"]["description"].startswith("thompson only: ")
    assert list(fields).index("gentle") < list(fields).index("seed")


def test_which_learners_carry_a_prior_they_say_themselves():
    assert {n for n, c in LEARNERS.items() if c.carries_prior} == {"pgrl", "thompson"}
    assert learner_class("fixed").patient_options(SPACE, {"best": [1, 1, 1]}) == {}


def test_a_version_3_session_hands_on_what_version_3_did():
    first = make_learner("thompson", SPACE, generator(1))
    for count in (8, 7, 9, 6):
        first.ask()
        first.tell(count)
    options = Thompson.patient_options(SPACE, first.learnt())
    old = make_learner("thompson", SPACE, generator(2), 3, **options)
    new = make_learner("thompson", SPACE, generator(2), **options)
    for learner in (old, new):
        for count in (7, 8, 7, 9):
            learner.ask()
            learner.tell(count)
    # The same windows and posterior; version 3 hands on its posterior under the guarded
    # prior (the next session's prior is computed from the stored state, by its version).
    restored = learner_from_json(SPACE, json.loads(json.dumps(old.to_json())))
    assert isinstance(restored, ThompsonV3) and restored.learnt() == old.learnt()
    assert old.learnt()["marginals"] == old.marginals()
    assert new.learnt()["marginals"] != new.marginals()
    assert new.best() == old.best()

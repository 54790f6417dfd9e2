"""scripts/first_session_bound.py: its told learners know the simulated patient exactly."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from app.adaptation.learners.base import Counted
from app.adaptation.learners.thompson import FATIGUE
from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.simulation.cohorts import builtin_cohort
from app.simulation.session import SessionSettings

_spec = importlib.util.spec_from_file_location(
    "first_session_bound",
    Path(__file__).resolve().parents[2] / "scripts" / "first_session_bound.py",
)
bound = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bound)


def test_the_informed_learner_expects_the_counts_the_simulated_patient_gives():
    # mixed: sensitivities, fatigue and distraction off any grid, so nothing matches by luck.
    patient = builtin_cohort("mixed").sample(generator(5))
    space = get_protocol("tapus-exp1").space(patient.personality)
    settings = SessionSettings()
    learner = bound.Informed(space, generator(1), patient=patient, settings=settings)
    for a, run in enumerate(learner.behaviours):
        for p, preferred in enumerate(learner.behaviours):
            other = dataclasses.replace(
                patient, preferred={**patient.preferred, **space.as_dict(preferred)}
            )
            for w in (0, 17, 29):
                start, end = w * 30.0, (w + 1) * 30.0
                kept = other.expected(space, run, start, end, changed_at=-math.inf)
                changed = other.expected(space, run, start, end, changed_at=start)
                assert learner.match[a, p] * learner.plain[w] == pytest.approx(kept)
                assert learner.match[a, p] * (learner.plain[w] - learner.lost[w]) == pytest.approx(
                    changed
                )


def test_thompson_told_the_fatigue_rules_out_every_other():
    patient = builtin_cohort("tapus2008").sample(generator(5))
    space = get_protocol("tapus-exp1").space(patient.personality)
    learner = bound.ToldThompson(space, generator(1), start=space.initial(), fatigue=0.015)
    learner.ask()
    learner.tell(12, Counted(exercises=12, start=0.0, end=30.0))
    assert learner.fatigue_posterior == pytest.approx((np.array(FATIGUE) == 0.015).astype(float))


def _run(capsys, monkeypatch, *args: str) -> dict:
    monkeypatch.setattr("sys.argv", ["first_session_bound.py", *args])
    bound.main()
    return json.loads(capsys.readouterr().out)


def test_later_sessions_start_from_the_last_posterior(capsys, monkeypatch):
    common = ("--cohort", "tapus2008", "--seeds", "7", "--patients", "3", "--sessions", "2")
    carried = _run(capsys, monkeypatch, *common)
    afresh = _run(capsys, monkeypatch, *common, "--afresh")
    one = _run(capsys, monkeypatch, *common[:-2])
    assert len(carried["efficiency_by_session"]) == 2
    # Session 1 is the one-session figure; session 2, on the same day's patients, gains
    # from what session 1 found.
    assert carried["efficiency"] == afresh["efficiency"] == one["efficiency"]
    assert "efficiency_by_session" not in one
    assert carried["efficiency_by_session"][1] > afresh["efficiency_by_session"][1] + 0.02

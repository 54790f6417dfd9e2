"""Fixtures for the report tests: patients with an intake, and sessions to report on."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from report_helpers import Clinic, Played, add_patient, add_session, clinic, play_full


@pytest.fixture
def make_patient(client, alice):
    """make_patient(code="P-0001", personality="introvert", headers=alice, birth_year=1951)."""

    def make(
        code: str = "P-0001",
        personality: str = "introvert",
        headers: dict[str, str] = alice,
        birth_year: int | None = 1951,
    ) -> int:
        return add_patient(client, headers, code, personality, birth_year)

    return make


@pytest.fixture
def new_session(client, alice):
    """new_session(patient_id, headers=alice, learner="thompson", **settings) -> Played."""

    def make(
        patient_id: int, headers: dict[str, str] = alice, learner: str = "thompson", **settings
    ) -> Played:
        return add_session(client, headers, patient_id, learner, **settings)

    return make


@pytest.fixture
def played(make_patient, new_session) -> Played:
    """A finished Thompson-sampling session of five minutes, with its survey."""
    return play_full(new_session(make_patient()))


@pytest.fixture
def other_clinic(sqlite_template, tmp_path) -> Iterator[Clinic]:
    """A second clinic's server on a database of its own, with clinician carol."""
    with clinic(sqlite_template, tmp_path) as other:
        yield other

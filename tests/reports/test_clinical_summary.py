"""The report's first page is a clinical summary on the clinic's clock; the engine's detail
is in an appendix; level labels are never cut mid-word."""

from __future__ import annotations

import io
import re

import pytest
from pypdf import PdfReader
from report_helpers import NOTE, Played, at

from app.adaptation.protocols import PROTOCOLS
from app.reports.charts import wrap_label

SITE = "Clinique des Lilas"
ENGINE_WORDS = ("Thompson", "Gamma-Poisson", "seed", "reward", "learner", "posterior")


@pytest.fixture
def settings(settings):
    """The clinic is in Paris: 09:00 UTC on 3 March 2025 is 10:00 there."""
    return settings.model_copy(update={"site_name": SITE, "timezone": "Europe/Paris"})


def pages(body: bytes) -> list[str]:
    return [page.extract_text() for page in PdfReader(io.BytesIO(body)).pages]


def flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


def test_the_first_page_says_who_when_what_and_has_a_line_to_sign(played: Played):
    first, *rest = pages(played.report("pdf").content)
    assert "Clinical summary" in first
    assert "Patient P-0001, born 1951" in first
    assert "Clinician alice" in first
    assert f"Site {SITE}" in first
    assert "Date Monday 3 March 2025" in first
    assert "Time 10:00\u201310:06 (Europe/Paris)" in first
    assert "Time exercising 5:00 of 5:00 planned (plus 1:00 paused)" in first
    assert "Exercises 43 (8.6 a minute)" in first
    assert "What suited the patient" in first and "To try next session" in first
    assert "Afterwards the patient said they preferred: Therapy style: Educative" in flat(first)
    assert "the robot can start from this patient's sessions" in flat(first)
    assert f"10:00 {NOTE}" in first  # the note, at its clinic time
    assert "Clinician's signature" in first
    for word in ENGINE_WORDS:
        assert word.lower() not in first.lower(), word
    appendix = flat(" ".join(rest))
    assert "Appendix: how the robot adapted, for researchers" in appendix
    assert "Gamma-Poisson" in appendix and "Seed 5" in appendix
    assert "Clock time (Europe/Paris)" in appendix
    assert "Started 2025-03-03 10:00 (Europe/Paris)" in appendix


def test_the_summary_shows_why_a_session_was_aborted(make_patient, new_session):
    s = new_session(make_patient(personality="extrovert"))
    s.post("start", at=at(0))
    s.window(0, 30, 4)
    s.post("abort", at=at(50), reason="patient felt dizzy")
    first = pages(s.report("pdf").content)[0]
    assert "How it ended aborted at 0:50" in first
    assert "Reason given patient felt dizzy" in first
    assert "This session ended early (0:50 of 5:00)" in flat(first)
    # An aborted session cannot be where the next one starts from.
    assert "start from this patient's sessions" not in flat(first)
    page = s.report("html").text
    assert "patient felt dizzy" in page and "(Europe/Paris)" in page
    assert "Clinician&#x27;s signature" in page


def test_the_summary_shows_why_a_session_was_stopped(make_patient, new_session):
    s = new_session(make_patient())
    s.post("start", at=at(0))
    s.window(0, 30, 4)
    s.post("stop", at=at(40), reason="the patient was tired")
    first = pages(s.report("pdf").content)[0]
    assert "How it ended stopped by the clinician at 0:40" in first
    assert "Reason given the patient was tired" in first


def test_level_labels_are_whole_in_the_pdf_and_the_charts(make_patient, new_session):
    s = new_session(make_patient(personality="extrovert"))
    s.post("start", at=at(0))
    for index in range(4):
        s.window(index * 30, index * 30 + 30, 3 + index)
    text = flat(" ".join(pages(s.report("pdf").content)))
    # Thompson sampling's table names every level: each is there in one piece.
    for label in ("Coach-like", "Very challenging", "Stimulating", "Encouragement-based"):
        assert label in text, label
    for protocol in PROTOCOLS.values():
        for personality in ("extrovert", "introvert"):
            for parameter in protocol.space(personality).parameters:
                for b in parameter.bins():
                    lines = wrap_label(b.label, 10).split("\n")
                    rejoined = "".join(
                        line if line.endswith("-") or i == len(lines) - 1 else line + " "
                        for i, line in enumerate(lines)
                    )
                    assert rejoined == b.label, lines

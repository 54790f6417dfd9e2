"""A researcher signs in to the study page, sees participants under pseudonyms, and no patients."""

from __future__ import annotations

import re

from harness import PASSWORD, add_clinician, add_patient, finished_session, sign_in
from playwright.sync_api import Page, expect

PSEUDONYM = re.compile(r"^R-[A-Z2-7]{10} \((extrovert|introvert)\)$")


def test_a_researcher_lands_on_the_study_page_and_sees_pseudonyms_only(page: Page, api, server):
    for i, code in enumerate(("S-31", "S-32")):
        patient = add_patient(api, code, "extrovert")
        finished_session(api, patient["id"], seed=50 + i)
    add_clinician(server.settings, "rita", PASSWORD, role="researcher")
    sign_in(page, "rita", lands_on="Study")
    nav = page.get_by_role("navigation", name="Main")
    expect(nav.get_by_role("link")).to_have_text(["Study"])  # no sessions, patients, approach
    labels = page.locator(".patient-group label")
    expect(labels).to_have_count(2)
    assert all(PSEUDONYM.match(text) for text in labels.all_inner_texts())
    page.wait_for_function("document.getElementById('study-extrovert')?.data !== undefined")
    rows = page.locator("#study-extrovert ~ .table-wrap tbody tr")
    expect(rows).to_have_count(2)
    for row in rows.all():
        expect(row.get_by_role("rowheader")).to_have_text(re.compile(r"^R-[A-Z2-7]{10}$"))
        expect(row.get_by_role("link")).to_have_count(0)  # a researcher opens no session
    assert "S-31" not in page.content() and "S-32" not in page.content()
    # The patients' page is not theirs: the address leads back to the study.
    page.goto("/#/patients")
    expect(page).to_have_url(re.compile(r"#/study$"))
    expect(page.get_by_role("heading", name="Study", exact=True)).to_be_visible()

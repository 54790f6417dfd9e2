"""New session: nobody chosen without asking, a patient who cannot be used says why, and the
researcher's options wait behind "Advanced"."""

from __future__ import annotations

import re

from harness import add_patient, assert_accessible, sign_in
from playwright.sync_api import Page, expect


def test_new_session_asks_for_the_patient_and_says_why_one_without_an_intake_cannot_be_used(
    page: Page, api
):
    ready = add_patient(api, "P-READY", "extrovert")
    fresh = add_patient(api, "P-FRESH", None)
    sign_in(page)

    page.goto(f"/#/sessions/new?patient={fresh['id']}")
    expect(page).to_have_title("New session · Attune")
    refused = page.get_by_role("alert").filter(has_text="P-FRESH")
    expect(refused).to_contain_text("P-FRESH has no personality intake yet")
    patient = page.get_by_label("Patient", exact=True)
    expect(patient).to_have_value("")  # not silently another patient
    expect(patient.locator("option").first).to_have_text("Choose a patient…")
    # Clinical choices up front; the learner, window, clock and seed wait behind "Advanced".
    expect(page.get_by_label("Session length (minutes)")).to_be_visible()
    expect(page.get_by_label("Learner")).to_be_hidden()
    expect(page.get_by_label("Random seed (optional)")).to_be_hidden()
    assert_accessible(page)

    page.get_by_role("button", name="Create session").click()
    expect(patient).to_be_focused()
    expect(page.locator(f"#{patient.get_attribute('id')}-error")).to_have_text(
        "Choose the patient this session is for."
    )
    assert api.get("/api/sessions").json()["total"] == 0

    patient.select_option(str(ready["id"]))
    expect(page.locator("fieldset.start-from select").first).to_be_visible()
    page.get_by_text("Advanced settings").click()
    expect(page.get_by_label("Learner")).to_be_visible()
    assert_accessible(page)
    page.get_by_role("button", name="Create session").click()
    expect(page.get_by_text("Shown only now")).to_be_visible()
    expect(page.get_by_text("Session 1 is ready for P-READY")).to_be_visible()
    assert_accessible(page)
    created = api.get("/api/sessions/1").json()
    assert created["patient_id"] == ready["id"]
    assert created["clock"] == "live" and created["learner"] == "thompson"  # clinical defaults

    # The link to record the intake goes to that patient.
    page.goto(f"/#/sessions/new?patient={fresh['id']}")
    page.get_by_role("link", name="Record P-FRESH's intake").click()
    expect(page.get_by_role("heading", name="Patient P-FRESH")).to_be_visible()


def test_new_session_offers_only_the_learners_that_can_search_the_protocols_parameters(
    page: Page, api
):
    add_patient(api, "P-PROX", "extrovert")
    sign_in(page)
    page.goto("/#/sessions/new?patient=1")
    page.get_by_text("Advanced settings").click()
    learner = page.get_by_label("Learner")
    expect(learner.locator("option", has_text="thompson")).to_have_count(1)
    # Mitsunaga's six continuous parameters: Thompson's grid of levels does not apply.
    page.get_by_role("radio", name=re.compile("Mitsunaga 2008")).check()
    expect(learner.locator("option", has_text="thompson")).to_have_count(0)
    expect(learner).to_have_value("pgrl")
    expect(learner.locator("option", has_text="pgrl-baseline")).to_have_count(1)

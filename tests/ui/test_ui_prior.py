"""The new-session page says what the learner will start from, and the clinician may choose."""

from __future__ import annotations

import re

from harness import add_patient, finished_session, open_advanced, sign_in
from playwright.sync_api import Page, expect


def test_the_new_session_page_offers_the_patients_last_session_and_lets_the_clinician_choose(
    page: Page, api
):
    patient = add_patient(api, "P-PRIOR", "extrovert")
    first = finished_session(api, patient["id"], seed=3)
    sign_in(page)
    page.goto(f"/#/sessions/new?patient={patient['id']}")
    open_advanced(page)
    page.get_by_label("Learner").select_option("thompson")
    priors = page.locator("fieldset.prior-from")
    expect(priors).to_contain_text(f"By default: what session {first['id']} of this patient learnt")
    # The clinic has no other patients: the population is offered but not available, and why.
    population = page.get_by_role("radio", name=re.compile("The clinic's other patients"))
    expect(population).to_be_disabled()
    expect(priors).to_contain_text("at least 5 other extrovert patients")
    # Said for a clinician: not the API's field name nor its values to send.
    expect(priors).not_to_contain_text("settings.prior")
    expect(priors).not_to_contain_text("choose 'population'")
    page.get_by_role("radio", name=re.compile("^Nothing")).check()
    page.get_by_role("radio", name=re.compile(r"^Simulated")).check()
    page.get_by_role("button", name="Create session").click()
    expect(page.get_by_text("Shown only now")).to_be_visible()
    listed = api.get("/api/sessions", params={"patient_id": patient["id"]}).json()["items"][0]
    newest = api.get(f"/api/sessions/{listed['id']}").json()
    assert newest["id"] != first["id"] and newest["prior"]["source"] == "none"
    # The live page says where its learner started from.
    page.get_by_role("link", name="Open the live session").click()
    page.get_by_text("Advanced: the learner and its settings").click()
    started = page.locator('.live-head dt:text-is("Learner started from") + dd')
    expect(started).to_be_visible()
    expect(started).to_have_text("nothing (a fresh start)")

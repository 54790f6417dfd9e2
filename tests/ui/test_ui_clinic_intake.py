"""The intake: a missing answer is said where the clinician looks; one press saves one intake."""

from __future__ import annotations

from harness import add_patient, assert_accessible, sign_in
from playwright.sync_api import Page, expect


def test_missing_answers_take_the_focus_and_a_double_click_saves_one_intake(page: Page, api):
    patient = add_patient(api, "P-INTAKE", None)
    sign_in(page)
    page.get_by_role("link", name="Patients").click()
    expect(page.get_by_role("row", name="P-INTAKE")).to_contain_text("no intake yet")
    assert_accessible(page)
    page.get_by_role("link", name="Record intake of P-INTAKE").click()
    expect(page).to_have_title("Patient P-INTAKE · Attune")
    page.get_by_label("Instrument").select_option("ipip-big5-extraversion-10")
    items = page.locator("fieldset.item")
    for i in (0, 1, 2, 4, 5, 6, 7, 8):  # items 4 and 10 left unanswered
        items.nth(i).get_by_label("Moderately accurate").check()
    assert_accessible(page)

    page.get_by_role("button", name="Score and save the intake").click()
    message = page.get_by_text("Item 4 has no answer yet, nor item 10: every item needs one.")
    expect(message).to_be_focused()
    expect(message).to_be_in_viewport()
    assert api.get(f"/api/patients/{patient['id']}/intakes").json() == []

    items.nth(3).get_by_label("Moderately accurate").check()
    items.nth(9).get_by_label("Moderately accurate").check()
    page.get_by_role("button", name="Score and save the intake").dblclick()
    expect(page.get_by_role("heading", name="Intake recorded")).to_be_focused()
    expect(page.locator(".intake-result")).to_have_count(1)  # shown once
    expect(page.get_by_role("button", name="Score and save the intake")).to_have_count(0)
    assert len(api.get(f"/api/patients/{patient['id']}/intakes").json()) == 1
    assert_accessible(page)

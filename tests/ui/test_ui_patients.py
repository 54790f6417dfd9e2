"""Patients: add one, find it by code, and record the personality intake on screen or from paper."""

from __future__ import annotations

import re

from harness import sign_in, unlabelled
from playwright.sync_api import Page, expect


def test_add_a_patient_answer_the_ipip_on_screen_then_type_in_an_epi(page: Page, console):
    console.allow(r"status of 409")  # the code taken, on purpose
    console.allow(r"status of 422")  # an EPI score out of range, on purpose
    sign_in(page)
    page.get_by_role("link", name="Patients").click()
    assert unlabelled(page) == []
    page.get_by_label("Clinic code").fill("P-0012")
    page.get_by_label("Birth year (optional)").fill("1957")
    page.get_by_role("button", name="Add patient").click()
    expect(page.get_by_role("heading", name=re.compile("Patient P-0012"))).to_be_visible()
    expect(page.get_by_text("Born 1957")).to_be_visible()

    # The IPIP questionnaire, answered on screen: the score, the class and the caveats.
    page.get_by_label("Instrument").select_option("ipip-big5-extraversion-10")
    items = page.locator("fieldset.item")
    expect(items).to_have_count(10)
    assert unlabelled(page) == []
    page.get_by_role("button", name="Score and save the intake").click()
    expect(page.get_by_text("Item 1 has no answer yet")).to_be_focused()
    for i in range(10):
        # "+" items (odd) very accurate, "-" items (even) very inaccurate: the most extrovert.
        answer = "Very accurate" if i % 2 == 0 else "Very inaccurate"
        items.nth(i).get_by_label(answer).check()
    page.get_by_role("button", name="Score and save the intake").click()
    # Saved: the form closes and the result shows once, as the latest intake.
    expect(page.get_by_role("heading", name="Intake recorded")).to_be_focused()
    expect(page.locator(".intake-form")).to_have_count(0)
    result = page.locator(".latest-intake .intake-result")
    expect(result).to_contain_text("Extraversion 50 (10\u201350); extrovert from 30")
    expect(result.locator(".badge")).to_have_text("extrovert")
    result.get_by_text("What this result does and does not mean").click()
    expect(result).to_contain_text("not clinical tests")
    expect(page.locator("h1 .badge")).to_have_text("extrovert")

    # An EPI typed in from paper: an out-of-range score is named next to its field, and a
    # Lie score of 5 or more is flagged.
    page.get_by_role("button", name="Record another intake").click()
    page.get_by_label("Instrument").select_option("epi")
    page.get_by_label(re.compile(r"^Extraversion \(E\)")).fill("7")
    page.get_by_label(re.compile(r"^Neuroticism \(N\)")).fill("30")
    page.get_by_label(re.compile(r"^Lie \(L\)")).fill("6")
    page.get_by_role("button", name="Score and save the intake").click()
    neuroticism = page.get_by_label(re.compile(r"^Neuroticism \(N\)"))
    expect(neuroticism).to_have_attribute("aria-invalid", "true")
    error = page.locator(f"#{neuroticism.get_attribute('id')}-error")
    expect(error).to_have_text("N must be 0-24, not 30")
    neuroticism.fill("10")
    page.get_by_role("button", name="Score and save the intake").click()
    result = page.locator(".latest-intake .intake-result")
    expect(result.locator(".badge")).to_have_text("introvert")
    expect(result.locator(".flag")).to_contain_text("Lie")
    expect(page.locator(".latest-intake .flag")).to_be_visible()
    expect(page.locator("h1 .badge")).to_have_text("introvert")

    # The list finds it by part of its code, any case; a taken code is said at the code field.
    page.get_by_role("link", name="Patients").click()
    page.get_by_label("Search by code").fill("0012")
    row = page.get_by_role("row", name=re.compile("P-0012"))
    expect(row).to_contain_text("introvert")
    page.get_by_label("Search by code").fill("nobody")
    expect(page.get_by_text("No patient code contains")).to_be_visible()
    page.get_by_label("Clinic code").fill("p-0012")
    page.get_by_role("button", name="Add patient").click()
    code = page.get_by_label("Clinic code")
    expect(code).to_have_attribute("aria-invalid", "true")
    expect(page.locator(f"#{code.get_attribute('id')}-error")).to_contain_text("taken")

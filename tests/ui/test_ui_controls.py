"""The clinician's controls and forms: pause and resume, freeze learning, errors in plain words."""

from __future__ import annotations

import re

from harness import (
    TABLET,
    add_patient,
    create_session,
    finished_session,
    open_advanced,
    overflowing,
    running_session,
    sign_in,
)
from playwright.sync_api import Page, expect


def test_new_session_errors_are_said_next_to_the_field_that_caused_them(page: Page, api, console):
    console.allow(r"status of 422")  # the invalid settings, on purpose
    add_patient(api, "P-FORM", "extrovert")
    sign_in(page)
    page.goto("/#/sessions/new")
    page.get_by_label("Patient", exact=True).select_option(label="P-FORM (extrovert)")
    open_advanced(page)
    window = page.get_by_label("Window (seconds)")
    window.fill("2")
    page.get_by_role("button", name="Create session").click()
    expect(window).to_have_attribute("aria-invalid", "true")
    expect(page.locator(f"#{window.get_attribute('id')}-error")).to_have_text(
        "Window length must be at least 5 seconds (got 2)"
    )
    window.fill("30")
    page.get_by_label("Adaptation gate").select_option("fixed")
    expect(page.get_by_label("Threshold (exercises per minute)")).to_be_visible()
    page.get_by_role("button", name="Create session").click()
    gate = page.get_by_label("Adaptation gate")
    expect(page.locator(f"#{gate.get_attribute('id')}-error")).to_have_text(
        "gate 'fixed' needs a threshold (exercises per minute)"
    )
    expect(window).not_to_have_attribute("aria-invalid", "true")
    page.get_by_label("Threshold (exercises per minute)").fill("20")
    page.get_by_role("button", name="Create session").click()
    expect(page.get_by_text("Shown only now")).to_be_visible()
    newest = api.get("/api/sessions").json()["items"][0]
    session = api.get(f"/api/sessions/{newest['id']}").json()
    assert session["settings"]["gate"] == "fixed" and session["settings"]["threshold"] == 20


def test_pause_resume_freeze_and_unfreeze_from_the_page(page: Page, api):
    session, _ = running_session(api)
    sign_in(page)
    page.goto(f"/#/sessions/{session['id']}")
    expect(page.locator(".live-page")).to_have_attribute("data-connection", "live")
    page.get_by_role("button", name="Pause").click()
    expect(page.locator(".badge.status-paused")).to_be_visible()
    expect(page.get_by_text(re.compile(r"Session time .* \(paused\)"))).to_be_visible()
    expect(page.locator(".log")).to_contain_text("Paused")
    page.get_by_role("button", name="Resume").click()
    expect(page.locator(".badge.status-running")).to_be_visible()

    page.get_by_role("button", name="Freeze learning").click()
    expect(page.locator(".tag")).to_have_text("Learning frozen")
    expect(page.get_by_text("Learning frozen: the robot holds its behaviour.")).to_be_visible()
    assert api.get(f"/api/sessions/{session['id']}").json()["control"] == "frozen"
    page.get_by_role("button", name="Unfreeze learning").click()
    expect(page.get_by_text("The learner decides the behaviour.")).to_be_visible()
    # Keyboard: the stop asks for a reason first, and "Keep going" leaves the session running.
    page.get_by_role("button", name="Stop session").focus()
    page.keyboard.press("Enter")
    expect(page.get_by_label("Reason for stopping (optional)")).to_be_focused()
    page.keyboard.press("Tab")
    expect(page.get_by_role("button", name="Yes, stop")).to_be_focused()
    page.keyboard.press("Tab")
    page.keyboard.press("Enter")
    expect(page.get_by_role("button", name="Stop session")).to_be_focused()
    assert api.get(f"/api/sessions/{session['id']}").json()["status"] == "running"


def test_every_page_fits_a_tablet_without_sideways_scrolling(page: Page, api):
    patient = add_patient(api, "P-TAB", "extrovert")
    finished_session(api, patient["id"], seed=5)
    live = create_session(api, patient["id"])
    page.set_viewport_size(TABLET)
    sign_in(page)
    for route, ready in [
        ("/", ".running-grid, tbody tr"),
        ("/patients", "tbody tr"),
        (f"/patients/{patient['id']}", "#history-chart .main-svg"),
        ("/sessions/new", "form.session-form"),
        (f"/sessions/{live['id']}", "#policy-chart .main-svg"),
        ("/study", "#study-extrovert .main-svg"),
    ]:
        page.goto(f"/#{route}")
        page.locator(ready).first.wait_for()
        assert overflowing(page) <= 0, f"{route} scrolls sideways on a tablet"

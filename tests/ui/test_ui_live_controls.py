"""The live page's controls as a clinician meets them: the keyboard focus, what a screen reader
hears, the level "Set by hand" offers, the devices' readiness, an abort with its reason."""

from __future__ import annotations

from harness import (
    STREAM_TIMEOUT_MS,
    add_patient,
    create_session,
    post_exercises,
    report_devices,
    running_session,
    sign_in,
)
from playwright.sync_api import Page, expect

COUNT_CHANGES = """sel => {
    window.__changes = 0;
    new MutationObserver(() => window.__changes++).observe(document.querySelector(sel),
        {childList: true, subtree: true, characterData: true});
}"""


def focused_key(page: Page) -> str:
    """The focused control's name, and whether it shows its focus ring."""
    return page.evaluate(
        """() => { const el = document.activeElement;
                   return `${el.textContent.trim()}|${el.matches(':focus-visible')}`; }"""
    )


def test_focus_stays_on_the_control_or_the_one_that_replaced_it(page: Page, api):
    patient = add_patient(api, "P-KEYS", "extrovert")
    session = create_session(api, patient["id"])
    sign_in(page)
    report_devices(api, session)  # Start goes ahead without asking
    page.goto(f"/#/sessions/{session['id']}")
    page.get_by_role("button", name="Start session").focus()
    for pressed, then in [("Start session", "Pause"), ("Pause", "Resume"), ("Resume", "Pause")]:
        assert focused_key(page).startswith(pressed)
        page.keyboard.press("Enter")
        expect(page.get_by_role("button", name=then, exact=True)).to_be_focused(
            timeout=STREAM_TIMEOUT_MS
        )
        assert focused_key(page) == f"{then}|true"
    page.keyboard.press("Tab")  # Freeze learning
    page.keyboard.press("Enter")
    expect(page.get_by_role("button", name="Unfreeze learning")).to_be_focused(
        timeout=STREAM_TIMEOUT_MS
    )
    page.get_by_role("button", name="Set", exact=True).focus()
    page.keyboard.press("Enter")
    expect(page.locator(".tag")).to_have_text("Set by hand", timeout=STREAM_TIMEOUT_MS)
    expect(page.get_by_role("button", name="Set", exact=True)).to_be_focused(
        timeout=STREAM_TIMEOUT_MS
    )
    assert focused_key(page) == "Set|true"


def test_the_behaviour_is_announced_only_when_it_changes(page: Page, api):
    session, start = running_session(api, "P-QUIET")
    sign_in(page)
    page.goto(f"/#/sessions/{session['id']}")
    expect(page.locator(".live-page")).to_have_attribute(
        "data-connection", "live", timeout=STREAM_TIMEOUT_MS
    )
    live_region = page.locator('.behaviour[aria-live="polite"]')
    expect(live_region).to_contain_text("Coach-like")
    page.evaluate(COUNT_CHANGES, '.behaviour[aria-live="polite"]')
    # Exercises and a note: the page re-reads after each, the behaviour stays.
    for n, seconds in enumerate((1, 2, 3), start=1):
        post_exercises(api, session, start, seconds)
        expect(page.locator("#exercise-total")).to_have_text(str(n), timeout=STREAM_TIMEOUT_MS)
    api.post(f"/api/sessions/{session['id']}/notes", json={"text": "steady"}).raise_for_status()
    expect(page.locator(".log")).to_contain_text("steady", timeout=STREAM_TIMEOUT_MS)
    assert page.evaluate("window.__changes") == 0
    # A change of behaviour: announced, once.
    api.post(
        f"/api/sessions/{session['id']}/override", json={"parameters": {"style": 3}}
    ).raise_for_status()
    expect(live_region).to_contain_text("Stimulating", timeout=STREAM_TIMEOUT_MS)
    post_exercises(api, session, start, 4)
    expect(page.locator("#exercise-total")).to_have_text("4", timeout=STREAM_TIMEOUT_MS)
    assert page.evaluate("window.__changes") == 1


def test_set_by_hand_offers_the_level_the_robot_has_now(page: Page, api):
    session, _ = running_session(api, "P-FOLLOW")
    sign_in(page)
    page.goto(f"/#/sessions/{session['id']}")
    level = page.get_by_label("Level", exact=True)
    expect(level.locator("option:checked")).to_have_text("Coach-like")
    # The behaviour changes elsewhere (another clinician, a script): the form follows it.
    api.post(
        f"/api/sessions/{session['id']}/override", json={"parameters": {"style": 4}}
    ).raise_for_status()
    expect(page.locator('.behaviour .param[data-parameter="style"] dd')).to_have_text(
        "Encouragement-based", timeout=STREAM_TIMEOUT_MS
    )
    expect(level.locator("option:checked")).to_have_text("Encouragement-based")
    # Set, untouched, keeps what the robot does rather than a level from the page's start.
    page.get_by_role("button", name="Set", exact=True).click()
    expect(page.locator(".log li").first).to_contain_text("style Encouragement-based")


def test_readiness_of_robot_and_scale_and_a_start_that_warns(page: Page, api):
    patient = add_patient(api, "P-READY", "extrovert")
    session = create_session(api, patient["id"])
    sid = session["id"]
    sign_in(page)
    report_devices(api, session, robot=False)  # the scale's bridge reports in, the robot not
    page.goto(f"/#/sessions/{sid}")
    robot = page.locator('.device[data-device="robot"]')
    expect(robot).to_contain_text("Not connected")
    expect(page.locator('.device[data-device="scale"]')).to_contain_text("Ready")
    page.get_by_role("button", name="Start session").click()
    warning = page.get_by_role("group", name="Start without every device?")
    expect(warning).to_contain_text("Not connected: the robot. Start anyway?")
    expect(page.get_by_role("button", name="Start anyway")).to_be_focused()
    assert api.get(f"/api/sessions/{sid}").json()["status"] == "created"
    page.get_by_role("button", name="Start anyway").click()
    expect(page.locator(".state-badge")).to_have_text("Running", timeout=STREAM_TIMEOUT_MS)
    # The robot reports in: its robot_status entry reaches the page, which re-reads.
    report_devices(api, session, scale=False)
    expect(robot).to_contain_text("Ready", timeout=STREAM_TIMEOUT_MS)


def test_abort_asks_to_confirm_and_keeps_the_reason(page: Page, api):
    session, _ = running_session(api, "P-ABORT")
    sid = session["id"]
    sign_in(page)
    page.goto(f"/#/sessions/{sid}")
    page.get_by_role("button", name="Abort session").click()
    reason = page.get_by_label("Reason for aborting")
    expect(reason).to_be_focused()
    page.get_by_role("button", name="Keep going").click()
    assert api.get(f"/api/sessions/{sid}").json()["status"] == "running"
    page.get_by_role("button", name="Abort session").click()
    page.get_by_label("Reason for aborting").fill("Patient felt unwell")
    page.get_by_role("button", name="Yes, abort").click()
    expect(page.locator(".state-badge")).to_have_text("Aborted", timeout=STREAM_TIMEOUT_MS)
    expect(page.get_by_role("button", name="Abort session")).to_have_count(0)
    events = api.get(f"/api/sessions/{sid}/events").json()
    assert events[-1]["type"] == "aborted"
    assert events[-1]["data"]["reason"] == "Patient felt unwell"

"""A whole session in the browser: create it, start it, watch it live, steer it, stop it, survey."""

from __future__ import annotations

import re
from datetime import datetime, timedelta

from harness import (
    STREAM_TIMEOUT_MS,
    add_patient,
    open_advanced,
    report_devices,
    sign_in,
    unlabelled,
)
from playwright.sync_api import Page, expect

TOTAL = "#exercise-total"


def chart(page: Page, element_id: str) -> list[dict]:
    """The plotly figure's traces as drawn on the page (plotly keeps them on the element)."""
    page.wait_for_function(f"document.getElementById('{element_id}').data !== undefined")
    return page.evaluate(
        f"""document.getElementById('{element_id}').data.map(t => ({{
            name: t.name, x: Array.from(t.x || []), y: Array.from(t.y || []),
            symbol: t.marker ? t.marker.symbol : null }}))"""
    )


def bars(page: Page, name: str) -> list[float]:
    return next(t["y"] for t in chart(page, "policy-chart") if t["name"] == name)


def test_create_start_watch_override_stop_and_survey(page: Page, server, api):
    patient = add_patient(api, "P-LIVE", "extrovert")
    sign_in(page)

    # New session: simulated clock, 5-minute session, 30-second windows.
    page.goto(f"/#/sessions/new?patient={patient['id']}")
    expect(page.get_by_label("Patient", exact=True)).to_have_value(str(patient["id"]))
    assert unlabelled(page) == []
    page.get_by_role("radio", name=re.compile(r"Experiment 1")).check()
    open_advanced(page)
    page.get_by_label("Learner").select_option("thompson")
    page.get_by_label("Session length (minutes)").fill("5")
    page.get_by_label("Window (seconds)").fill("30")
    page.get_by_role("radio", name=re.compile(r"^Simulated")).check()
    page.get_by_role("button", name="Create session").click()

    # The device tokens, once, with the bridge command ready to copy.
    expect(page.get_by_text("Shown only now")).to_be_visible()
    scale_token = page.get_by_label("Scale token").input_value()
    assert len(scale_token) > 20 and page.get_by_label("Robot token").input_value()
    session_id = int(re.search(r"Session (\d+) is ready", page.locator("h2").first.inner_text())[1])
    command = page.get_by_label(re.compile("Scale bridge command")).input_value()
    assert command == (
        f"attune scale bridge --serial /dev/ttyUSB0 --server {server.url} "
        f"--session {session_id} --token {scale_token}"
    )
    tokens = {"robot_token": page.get_by_label("Robot token").input_value()}
    report_devices(api, {"id": session_id, "scale_token": scale_token, **tokens})
    page.get_by_role("link", name="Open the live session").click()

    # Not started: the robot's starting behaviour in large type; start it from the page.
    expect(page.locator(".state-badge")).to_have_text("Not started")
    expect(page.locator(".tag")).to_have_text("Starting behaviour")
    page.get_by_role("button", name="Start session").click()
    expect(page.locator(".badge.status-running")).to_be_visible()
    expect(page.locator(".live-page")).to_have_attribute("data-connection", "live")
    assert unlabelled(page) == []
    page.evaluate("window.__notReloaded = true")

    started = datetime.fromisoformat(api.get(f"/api/sessions/{session_id}").json()["started_at"])
    scale = {"Authorization": f"Bearer {scale_token}"}

    def at(seconds: float) -> str:
        return (started + timedelta(seconds=seconds)).isoformat()

    def exercises(*seconds: float) -> None:
        events = [{"id": f"e-{s}", "occurred_at": at(s), "count": 1} for s in seconds]
        answer = api.post(
            f"/api/sessions/{session_id}/exercise-events", json={"events": events}, headers=scale
        )
        assert answer.status_code == 200, answer.text
        assert {r["status"] for r in answer.json()["results"]} == {"accepted"}

    def clock(seconds: float) -> None:
        answer = api.post(f"/api/sessions/{session_id}/clock", json={"now": at(seconds)})
        assert answer.status_code == 200, answer.text

    # The scale posts while the page watches: the total follows within about a second.
    expect(page.locator(TOTAL)).to_have_text("0")
    exercises(1, 2, 3, 4, 5)
    expect(page.locator(TOTAL)).to_have_text("5", timeout=STREAM_TIMEOUT_MS)
    expect(page.get_by_text("This window: 5 (window 1")).to_be_visible(timeout=STREAM_TIMEOUT_MS)
    assert bars(page, "running window so far") == [5]

    # The clock passes the window's end: it closes, the charts grow.
    clock(31)
    expect(page.get_by_text(re.compile(r"This window: 0 \(window 2"))).to_be_visible(
        timeout=STREAM_TIMEOUT_MS
    )
    assert bars(page, "exercises per window") == [5]
    exercises(32, 33, 34)
    clock(61)
    expect(page.locator(TOTAL)).to_have_text("8", timeout=STREAM_TIMEOUT_MS)
    expect(page.get_by_text(re.compile(r"This window: 0 \(window 3"))).to_be_visible(
        timeout=STREAM_TIMEOUT_MS
    )
    assert bars(page, "exercises per window") == [5, 3]
    style = next(t for t in chart(page, "hist-style") if t["name"] == "time at level")
    assert round(sum(style["y"])) == 100  # shares of the 61 s so far
    expect(page.get_by_text("2 windows learnt from")).to_be_visible()
    # The card follows the learner's behaviour window by window, as the robot is told it.
    now = api.get(f"/api/sessions/{session_id}/robot-command").json()["parameters"]
    for parameter in now:
        shown = page.locator(f'.behaviour .param[data-parameter="{parameter["name"]}"] dd')
        expect(shown).to_have_text(parameter["label"])
    segments = api.get(f"/api/sessions/{session_id}/timeline").json()["segments"]
    style_line = next(t for t in chart(page, "policy-chart") if t["name"] == "Therapy style")
    assert style_line["y"] == [s["behaviour"]["style"] for s in segments] + [now[0]["level"]]

    # Set the style by hand: the card shows it and says who decides.
    page.get_by_label("Set by hand", exact=True).select_option("style")
    page.get_by_label("Level", exact=True).select_option(label="Encouragement-based")
    page.get_by_role("button", name="Set", exact=True).click()
    card_style = page.locator('.behaviour .param[data-parameter="style"] dd')
    expect(card_style).to_have_text("Encouragement-based")
    expect(page.locator(".tag")).to_have_text("Set by hand")
    expect(page.locator(".log")).to_contain_text("Set by hand: style Encouragement-based")
    robot = api.get(f"/api/sessions/{session_id}/robot-command").json()
    assert robot["parameters"][0]["label"] == "Encouragement-based"
    page.get_by_role("button", name="Give control back to the learner").click()
    expect(page.locator(".tag")).not_to_have_text("Set by hand")

    # A note for the timeline.
    page.get_by_label("Note for the timeline").fill("Patient asked for a break soon")
    page.get_by_role("button", name="Add note").click()
    expect(page.locator(".log")).to_contain_text("Note: Patient asked for a break soon")
    expect(page.get_by_label("Note for the timeline")).to_have_value("")

    # Stop, with a confirmation; the survey comes up.
    page.get_by_role("button", name="Stop session").click()
    page.get_by_role("button", name="Yes, stop").click()
    expect(page.locator(".badge.status-finished")).to_be_visible()
    expect(page.get_by_role("heading", name=re.compile("the patient's survey"))).to_be_visible()
    expect(page.get_by_role("button", name="Start session")).to_have_count(0)
    assert unlabelled(page) == []

    preferred = page.get_by_role("group", name="Preferred therapy style")
    preferred.get_by_label("Stimulating").check()
    page.get_by_role("group", name="Preferred interaction distance").get_by_label("1.2 m").check()
    page.get_by_role("group", name="Preferred robot speed").get_by_label("0.1 m/s").check()
    page.get_by_role("group", name="The robot was friendly").get_by_label("6").check()
    page.get_by_role("button", name="Save the survey").click()
    expect(page.locator(".survey-summary")).to_contain_text("Stimulating")

    # The cross: the stated preference on the time-per-level chart, as in Tapus Fig. 6-9.
    page.wait_for_function(
        "document.getElementById('hist-style').data.some(t => t.name === 'Stated preference')"
    )
    drawn = chart(page, "hist-style")
    cross = next(t for t in drawn if t["name"] == "Stated preference")
    bars_at = next(t for t in drawn if t["name"] == "time at level")
    assert cross["symbol"] == "x" and cross["x"] == [3]
    assert cross["y"] == [bars_at["y"][2]]  # on top of the "Stimulating" bar
    distance = next(t for t in chart(page, "hist-distance") if t["name"] == "Stated preference")
    assert distance["x"] == [2]
    survey = api.get(f"/api/sessions/{session_id}").json()["survey"]
    assert survey["preferred"] == {"style": 3, "distance": 2, "speed": 1}
    assert survey["ratings"] == {"friendly": 6}
    for fmt in ("html", "pdf", "csv", "json", "fhir"):
        link = page.locator(f"a[data-format={fmt}]")
        assert link.get_attribute("href") == f"/api/sessions/{session_id}/report?format={fmt}"

    # All of it without a reload.
    assert page.evaluate("window.__notReloaded") is True

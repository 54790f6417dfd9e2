"""Pencils the server would not count: the clinician sees them on the live page and decides."""

from __future__ import annotations

from harness import add_patient, create_session, sign_in
from playwright.sync_api import Page, expect


def _started_with_two_held(api, code: str) -> tuple[int, list[dict], dict]:
    """A started live session, two held events for its scale to send, and the scale's header."""
    patient = add_patient(api, code, "extrovert")
    session = create_session(api, patient["id"], clock="live", settings={"seed": 3})
    sid = session["id"]
    api.post(f"/api/sessions/{sid}/start").raise_for_status()
    now = api.get("/api/time").json()["now"]
    scale = {"Authorization": f"Bearer {session['scale_token']}"}
    held = [
        {"id": "b-1", "occurred_at": now, "count": 2, "reason": "HTTP 422: ahead of the clock"},
        {"id": "b-2", "occurred_at": now, "count": 1, "reason": "before the session started"},
    ]
    return sid, held, scale


def _count_first_discard_second(page: Page, rows) -> None:
    """Count the first held event (2 pencils) and discard the other, checking the page."""
    rows.first.get_by_role("button", name="Count it").click()
    expect(page.locator("#exercise-total")).to_have_text("2")
    expect(rows).to_have_count(1)
    rows.first.get_by_role("button", name="Discard").click()
    expect(page.get_by_text("Pencils not counted")).to_be_hidden()


def test_held_pencils_are_shown_and_counted_or_discarded(page: Page, server, api):
    sid, held, scale = _started_with_two_held(api, "P-HELD")
    sign_in(page)
    page.goto(f"/#/sessions/{sid}")
    expect(page.locator(".live-page")).to_have_attribute("data-connection", "live")
    expect(page.get_by_text("Pencils not counted")).to_be_hidden()
    api.post(f"/api/sessions/{sid}/held-events", json={"events": held}, headers=scale)
    # Arrives over the stream: no reload.
    rows = page.locator(".held-events li")
    expect(rows).to_have_count(2)
    expect(rows.first).to_contain_text("2 pencils at")
    expect(rows.first).to_contain_text("ahead of the clock")
    _count_first_discard_second(page, rows)
    decided = {e["id"]: e["status"] for e in api.get(f"/api/sessions/{sid}/held-events").json()}
    assert decided == {"b-1": "accepted", "b-2": "discarded"}


def test_held_pencils_can_still_be_decided_once_the_session_has_ended(page: Page, server, api):
    sid, held, scale = _started_with_two_held(api, "P-HELD-END")
    api.post(f"/api/sessions/{sid}/held-events", json={"events": held}, headers=scale)
    api.post(f"/api/sessions/{sid}/stop", json={}).raise_for_status()
    sign_in(page)
    page.goto(f"/#/sessions/{sid}")
    expect(page.locator(".state-badge")).to_have_text("Finished")
    rows = page.locator(".held-events li")
    expect(rows).to_have_count(2)
    expect(page.get_by_text("counting one adds it to the session's total")).to_be_visible()
    _count_first_discard_second(page, rows)
    decided = {e["id"]: e for e in api.get(f"/api/sessions/{sid}/held-events").json()}
    assert decided["b-1"]["status"] == "accepted" and decided["b-1"]["counted_after_end"]
    assert decided["b-2"]["status"] == "discarded"

"""The dashboard opens onto the running session, and follows it through a server restart."""

from __future__ import annotations

from harness import (
    STREAM_TIMEOUT_MS,
    add_patient,
    create_session,
    post_exercises,
    running_session,
    sign_in,
)
from playwright.sync_api import Page, expect


def test_the_overview_puts_the_running_session_one_click_away(page: Page, api):
    session, _ = running_session(api)
    finished = add_patient(api, "P-IDLE", "introvert")
    create_session(api, finished["id"])  # created, not started: in the table, not running
    sign_in(page)
    card = page.locator(".running-card")
    expect(card).to_have_count(1)
    expect(card).to_contain_text("P-RUN")
    expect(page.locator("tbody tr")).to_have_count(2)
    card.get_by_role("link", name="Open live session").click()
    expect(page.get_by_role("heading", name=f"Session {session['id']} · P-RUN")).to_be_visible()
    expect(page.locator(".live-page")).to_have_attribute("data-connection", "live")


def test_the_live_page_reconnects_after_a_server_restart_and_catches_up(
    page: Page, server, api, console
):
    # While the server is down the browser's requests fail, and it says so in the console.
    console.allow(r"net::ERR_")
    session, start = running_session(api)
    sign_in(page)
    page.goto(f"/#/sessions/{session['id']}")
    expect(page.locator(".live-page")).to_have_attribute("data-connection", "live")
    post_exercises(api, session, start, 1, 2)
    expect(page.locator("#exercise-total")).to_have_text("2")
    page.evaluate("window.__notReloaded = true")

    server.stop()
    expect(page.locator(".state-badge")).to_have_text("Connection lost")
    server.start()  # the same database, the same port
    post_exercises(api, session, start, 3, 4, 5)  # while the page is still away
    expect(page.locator(".state-badge")).to_have_text("Running", timeout=10000)
    expect(page.locator("#exercise-total")).to_have_text("5", timeout=STREAM_TIMEOUT_MS)
    post_exercises(api, session, start, 6)
    expect(page.locator("#exercise-total")).to_have_text("6", timeout=STREAM_TIMEOUT_MS)
    assert page.evaluate("window.__notReloaded") is True

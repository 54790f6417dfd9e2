"""The live page's one state: the badge, the connection lost and back, a device gone quiet, the
clinic's time zone."""

from __future__ import annotations

import re
from collections.abc import Iterator
from datetime import datetime, timedelta

import pytest
from harness import (
    LAPTOP,
    STREAM_TIMEOUT_MS,
    add_patient,
    assert_accessible,
    create_session,
    finished_session,
    report_devices,
    sign_in,
)
from playwright.sync_api import Browser, Error, Page, Route, expect


def test_one_state_badge_from_start_to_finish(page: Page, api):
    patient = add_patient(api, "P-STATE", "extrovert")
    session = create_session(api, patient["id"])
    sign_in(page)
    report_devices(api, session)
    page.goto(f"/#/sessions/{session['id']}")
    badge = page.locator(".state-badge")
    robot = page.locator('.device[data-device="robot"]')
    expect(badge).to_have_text("Not started")
    expect(robot).to_contain_text("Ready")
    expect(page.locator(".adapt-state")).to_have_text("Begins with the session")
    expect(page).to_have_title(f"Session {session['id']} · P-STATE · Not started · Attune")
    assert_accessible(page)
    # The devices report in again, as they do every 2 s: a report is ready for 15 s only, and
    # under load the checks above can take that long; a device gone quiet would make Start ask.
    report_devices(api, session)
    expect(robot).to_contain_text("Ready")
    expect(page.locator('.device[data-device="scale"]')).to_contain_text("Ready")
    page.get_by_role("button", name="Start session").click()
    expect(badge).to_have_text("Running", timeout=STREAM_TIMEOUT_MS)
    assert_accessible(page)
    page.get_by_role("button", name="Pause").click()
    expect(badge).to_have_text("Paused", timeout=STREAM_TIMEOUT_MS)
    expect(page.locator(".adapt-state")).to_have_text("Waiting while paused")
    assert_accessible(page)
    # No second state anywhere: the card says who decides, not whether it runs.
    expect(page.locator(".tag")).to_have_text("The learner decides")
    page.get_by_role("button", name="Resume").click()
    page.get_by_role("button", name="Stop session").click()
    expect(page.get_by_role("button", name="Yes, stop")).to_be_visible()
    assert_accessible(page)  # the stop's confirmation, its reason field open
    page.get_by_role("button", name="Yes, stop").click()
    expect(badge).to_have_text("Finished", timeout=STREAM_TIMEOUT_MS)
    expect(page).to_have_title(f"Session {session['id']} · P-STATE · Finished · Attune")
    expect(page.get_by_text("Live", exact=True)).to_have_count(0)
    expect(page.locator(".adapt-state")).to_have_text("Session over")
    assert_accessible(page)
    # Nothing waits for the devices any more: no "Not connected" to alarm anyone.
    expect(robot).to_be_hidden()


@pytest.fixture
def own_page(browser: Browser, server) -> Iterator[Page]:
    """A page of its own (its clock can be installed without touching the shared page's),
    failing the test on any console error but the failed requests of a stopped server."""
    context = browser.new_context(viewport=LAPTOP, base_url=server.url)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.on(
        "console",
        lambda m: m.type == "error" and "net::ERR_" not in m.text and errors.append(m.text),
    )
    yield page
    context.close()
    assert not errors, f"browser console errors: {errors}"


def test_offline_the_page_says_so_freezes_and_recovers(own_page: Page, server, api):
    page = own_page
    patient = add_patient(api, "P-OFF", "extrovert")
    session = create_session(api, patient["id"], clock="live")
    api.post(f"/api/sessions/{session['id']}/start").raise_for_status()
    sign_in(page)
    page.goto(f"/#/sessions/{session['id']}")
    expect(page.locator(".live-page")).to_have_attribute(
        "data-connection", "live", timeout=STREAM_TIMEOUT_MS
    )
    pause = page.get_by_role("button", name="Pause")
    expect(pause).to_be_enabled()
    # Real time, not a page clock: the server's ticks re-read the session, which restates
    # the server's time, so only the wall moves this clock for sure.
    session_time = page.get_by_text(re.compile(r"^Session time \d+:\d\d of"))
    before = session_time.inner_text()
    expect(session_time).not_to_have_text(before, timeout=STREAM_TIMEOUT_MS)  # it runs on

    server.stop()
    expect(page.locator(".state-badge")).to_have_text("Connection lost")
    stopped = session_time.inner_text()
    page.wait_for_timeout(2500)
    assert session_time.inner_text() == stopped  # offline, the clock stops
    expect(page.get_by_role("alert").filter(has_text="Connection lost")).to_be_visible()
    expect(page.locator(".stale-note")).to_contain_text("not updated while the connection is lost")
    expect(pause).to_be_disabled()
    expect(page.get_by_role("button", name="Add note")).to_be_disabled()
    expect(page.get_by_role("button", name="Set", exact=True)).to_be_disabled()
    assert_accessible(page)

    server.start()
    expect(page.locator(".state-badge")).to_have_text("Running", timeout=STREAM_TIMEOUT_MS)
    expect(pause).to_be_enabled()
    expect(page.locator(".stale-note")).to_be_hidden()


def test_a_device_gone_quiet_shows_though_the_stream_says_nothing(own_page: Page, api):
    page = own_page
    patient = add_patient(api, "P-SILENT", "extrovert")
    session = create_session(api, patient["id"])
    read_url = f"**/api/sessions/{session['id']}"
    report_devices(api, session)
    # The page's clock stands still: its timers run only when it is moved on, below.
    page.clock.install()
    page.clock.pause_at(datetime.now() + timedelta(seconds=1))
    sign_in(page)
    page.goto(f"/#/sessions/{session['id']}")
    live = page.locator(".live-page")
    expect(live).to_have_attribute("data-connection", "live", timeout=STREAM_TIMEOUT_MS)
    robot = page.locator('.device[data-device="robot"]')
    expect(robot).to_contain_text("Ready")
    with page.expect_response(read_url):
        page.clock.run_for(1000)  # the re-read that catches up once the stream is open

    # From now on the server answers as it does once the robot is silent for 15 s: silence
    # makes no log entry, so only the page's own re-read can bring it.
    def later(route: Route) -> None:
        try:
            answer = route.fetch()
            read = answer.json()
            read["devices"]["robot"]["state"] = "missing"
            route.fulfill(response=answer, json=read)
        except Error:
            pass  # the page moved on (the test ended) while the server answered

    page.route(read_url, later)
    page.clock.run_for(5000)  # the page re-reads the session every 5 s while it is open
    expect(robot).to_contain_text("Not connected")
    page.get_by_role("button", name="Start session").click()
    expect(page.get_by_role("group", name="Start without every device?")).to_be_visible()


def test_times_are_in_the_clinic_time_zone_and_say_so(page: Page, api):
    patient = add_patient(api, "P-ZONE", "extrovert")
    session = create_session(api, patient["id"])
    page.route(
        "**/api/time",
        lambda route: route.fulfill(
            json={"now": "2026-01-05T12:00:00+00:00", "timezone": "America/New_York"}
        ),
    )
    created = api.get(f"/api/sessions/{session['id']}").json()["created_at"]
    try:
        sign_in(page)
        page.goto(f"/#/sessions/{session['id']}")
        shown = page.evaluate(
            """([iso, zones]) => zones.map(timeZone => new Intl.DateTimeFormat(undefined,
                {dateStyle: "medium", timeStyle: "short", timeZone}).format(new Date(iso)))""",
            [created, ["America/New_York", "UTC"]],
        )
        assert shown[0] != shown[1]  # the clinic's clock, not the browser's (UTC here)
        expect(page.locator(".live-head .muted").first).to_contain_text(
            f"created {shown[0]} (America/New_York)"
        )
    finally:
        page.unroute("**/api/time")


def test_printed_page_has_the_figures_without_the_controls(page: Page, api):
    patient = add_patient(api, "P-PRINT", "extrovert")
    session = finished_session(api, patient["id"], seed=3)
    sign_in(page)
    page.goto(f"/#/sessions/{session['id']}")
    page.locator("#policy-chart .main-svg").first.wait_for()
    page.emulate_media(media="print")
    try:
        for hidden in (".topbar", ".head-controls", ".note-slot", ".override-slot"):
            expect(page.locator(hidden)).to_be_hidden()
        expect(page.get_by_role("button")).to_have_count(0)
        # The charts are drawn at the paper's width, their tables open beside them.
        page.wait_for_function("document.getElementById('policy-chart').layout.width === 680")
        table = page.locator("#policy-chart + details table")
        expect(table).to_be_visible()
        expect(table.locator("tbody tr")).to_have_count(len(session["windows"]))
    finally:
        page.emulate_media(media="screen")
    page.wait_for_function("document.getElementById('policy-chart').layout.width == null")
    expect(page.locator("#policy-chart + details table")).to_be_hidden()


def test_a_chart_says_where_its_figures_are_when_plotly_cannot_load(page: Page, api, console):
    console.allow(r"net::ERR_FAILED")  # the browser logs the blocked chart library
    patient = add_patient(api, "P-NOPLOT", "extrovert")
    session = create_session(api, patient["id"])
    page.route("**/vendor/plotly.min.js", lambda route: route.abort())
    try:
        sign_in(page)
        page.goto(f"/#/sessions/{session['id']}")
        for chart in ("#policy-chart", "#hist-style"):
            expect(page.locator(f"{chart} .chart-placeholder")).to_have_text(
                "The chart could not be drawn; its table has the same figures."
            )
        expect(page.get_by_role("alert").filter(has_text="did not load")).to_be_visible()
        page.get_by_text("Therapy style as a table").click()
        expect(
            page.get_by_role("table", name="Therapy style: share of session time")
        ).to_be_visible()
    finally:
        page.unroute("**/vendor/plotly.min.js")

"""The sessions overview at a clinic's scale: filters, pages, and archiving what is done with."""

from __future__ import annotations

import re
from datetime import UTC, datetime
from zoneinfo import ZoneInfo

from harness import add_patient, assert_accessible, create_session, running_session, sign_in
from playwright.sync_api import Page, expect

ROWS = "#main tbody tr"
ZONE = "Asia/Kathmandu"  # +05:45: no browser's own zone by chance, and minutes that differ
NOW = datetime.now(UTC).isoformat()
TO = "\u2013"  # the en dash between the first and the last row shown


def test_the_overview_filters_by_patient_status_date_and_code_and_goes_page_by_page(
    page: Page, api
):
    waiting = add_patient(api, "P-WAIT", "introvert")
    for _ in range(26):
        create_session(api, waiting["id"])
    running, _ = running_session(api, "P-RUN")
    # The clinic's time zone, as GET /api/time names it (ATTUNE_TIMEZONE): times show in it.
    page.route("**/api/time", lambda route: route.fulfill(json={"now": NOW, "timezone": ZONE}))
    sign_in(page)
    expect(page).to_have_title("Sessions · Attune")
    expect(page.get_by_role("columnheader", name=f"Created ({ZONE})")).to_be_visible()
    created = datetime.fromisoformat(running["created_at"]).astimezone(ZoneInfo(ZONE))
    expect(page.locator(ROWS).first).to_contain_text(f"{created.hour % 12 or 12}:{created:%M}")
    expect(page.locator(ROWS)).to_have_count(25)
    expect(page.get_by_text(f"Sessions 1{TO}25 of 27")).to_be_visible()
    assert_accessible(page)
    page.get_by_role("button", name="Next page").click()
    expect(page.locator(ROWS)).to_have_count(2)
    expect(page.get_by_text(f"Sessions 26{TO}27 of 27")).to_be_visible()
    page.get_by_role("button", name="Previous page").click()
    expect(page.locator(ROWS)).to_have_count(25)

    page.get_by_label("Status").select_option(label="Running")
    expect(page.locator(ROWS)).to_have_count(1)
    expect(page.locator(ROWS).first).to_contain_text(f"Session {running['id']}")
    assert "status=running" in page.url  # a reload or a shared link keeps the filter
    page.reload()
    expect(page.get_by_label("Status")).to_have_value("running")
    expect(page.locator(ROWS)).to_have_count(1)
    page.get_by_label("Status").select_option(label="Any status")

    page.get_by_label("Patient", exact=True).select_option(label="P-WAIT")
    expect(page.get_by_text(f"Sessions 1{TO}25 of 26")).to_be_visible()
    page.get_by_label("Patient", exact=True).select_option(label="All patients")
    page.get_by_label("Patient code contains").fill("run")
    expect(page.locator(ROWS)).to_have_count(1)
    page.get_by_label("Patient code contains").fill("")
    page.get_by_label("Created to").fill("2020-01-01")
    expect(page.get_by_text("No session matches these filters.")).to_be_visible()
    assert_accessible(page)


def test_archiving_a_session_that_never_started_hides_it_and_undo_brings_it_back(page: Page, api):
    patient = add_patient(api, "P-OLD", "extrovert")
    unused = create_session(api, patient["id"])
    kept = create_session(api, patient["id"])
    sign_in(page)
    expect(page.locator(ROWS)).to_have_count(2)
    page.get_by_role("button", name=f"Archive session {unused['id']}").click()
    expect(page.get_by_role("status")).to_contain_text(f"Session {unused['id']} archived")
    expect(page.locator(ROWS)).to_have_count(1)
    expect(page.locator(ROWS).first).to_contain_text(f"Session {kept['id']}")
    expect(page.get_by_role("button", name="Undo")).to_be_focused()
    listed = api.get("/api/sessions", params={"archived": "true"}).json()["items"]
    assert [s["id"] for s in listed] == [unused["id"]] and listed[0]["archived"] is True

    page.get_by_label("Show").select_option(label="Archived sessions")
    expect(page.locator(ROWS)).to_have_count(1)
    expect(page.locator(ROWS).first).to_contain_text("Archived")
    assert_accessible(page)
    page.get_by_role("button", name=f"Unarchive session {unused['id']}").click()
    expect(page.get_by_text("No session matches these filters.")).to_be_visible()
    page.get_by_label("Show").select_option(label="Current sessions")
    expect(page.locator(ROWS)).to_have_count(2)
    expect(page.get_by_role("row", name=re.compile(f"Session {unused['id']}"))).to_be_visible()

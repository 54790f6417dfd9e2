"""The live page through a killed worker and a database outage (``attune serve --workers``
on PostgreSQL): it says what is wrong, retries by itself, and misses nothing once back."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator

import httpx
import pytest
from harness import sign_in as sign_in_page
from playwright.sync_api import Browser, Page, expect
from private_postgres import private_postgres
from servers import add_clinician, live_session, sign_in
from workers import Served, attune_serve, wait_for

from app.db import utcnow
from app.migrate import upgrade

WAIT_MS = 90_000  # generous: a killed worker's replacement imports the app on a loaded machine

# Every entry the page's own EventSource delivers, by id: Chromium reconnects by itself,
# sending Last-Event-ID, after the server sent ``retry: 1000``.
RECORD_STREAM = """async (sid) => {
  window.seen = [];
  const types = (await (await fetch('/api/event-types')).json()).items.map((i) => i.type);
  const source = new EventSource(`/api/sessions/${sid}/stream`);
  for (const type of types) source.addEventListener(type, (m) => window.seen.push(+m.lastEventId));
}"""


@pytest.fixture
def page_on(browser: Browser) -> Iterator:
    contexts = []

    def open_page(served: Served) -> Page:
        context = browser.new_context(base_url=served.url)
        contexts.append(context)
        return context.new_page()

    yield open_page
    for context in contexts:
        context.close()


def pencil(url: str, session_id: int, token: str, n: int) -> None:
    """One pencil on a fresh connection, sent again until answered (as the bridge does)."""
    body = {"events": [{"id": f"p{n}", "occurred_at": utcnow().isoformat(), "count": 1}]}
    headers = {"Authorization": f"Bearer {token}"}

    def answered() -> bool:
        try:
            answer = httpx.post(
                f"{url}/api/sessions/{session_id}/exercise-events",
                headers=headers,
                json=body,
                timeout=30,
            )
        except httpx.TransportError:
            return False
        return answer.status_code == 200

    wait_for(answered, WAIT_MS / 1000, f"pencil {n} to be answered")


def open_live_page(page: Page, session_id: int) -> None:
    sign_in_page(page, "alice")
    page.goto(f"/#/sessions/{session_id}")
    expect(page.locator(".live-page")).to_have_attribute("data-connection", "live")


def test_the_live_page_follows_the_session_through_a_killed_worker(
    page_on, own_postgres_database, tmp_path
):
    with own_postgres_database("_ui_workers") as url:
        upgrade(url)
        add_clinician(url)
        # Two workers start faster than four (tests/operations/test_workers.py has four).
        with attune_serve(url, tmp_path, workers=2) as served:
            with httpx.Client(base_url=served.url, timeout=30) as api:
                clinician = sign_in(api)
                session_id, token = live_session(api, clinician, "P-UI-KILL")
            page = page_on(served)
            open_live_page(page, session_id)
            page.evaluate(RECORD_STREAM, session_id)
            for n in range(3):
                pencil(served.url, session_id, token, n)
            expect(page.locator("#exercise-total")).to_have_text("3")
            # Every worker holding one of the browser's connections, its streams' among them
            # (the page's polls keep its other connections open too: they cannot be told apart).
            streaming = set(served.connections().values())
            assert streaming
            for worker in streaming:
                os.kill(worker, signal.SIGKILL)
            for n in range(3, 6):
                pencil(served.url, session_id, token, n)
            expect(page.locator("#exercise-total")).to_have_text("6", timeout=WAIT_MS)
            expect(page.locator(".live-page")).to_have_attribute(
                "data-connection", "live", timeout=WAIT_MS
            )
            with httpx.Client(base_url=served.url, timeout=30) as api:
                log = api.get(
                    f"/api/sessions/{session_id}/events",
                    headers=clinician,
                    params={"limit": 5000},
                ).json()
            seqs = [e["seq"] for e in log]
            wait_for(
                lambda: page.evaluate("window.seen.length") >= len(seqs),
                WAIT_MS / 1000,
                "Chromium's own stream to catch up",
            )
            # No gap and no duplicate across the reconnect, and served by another worker.
            assert page.evaluate("window.seen") == seqs
            assert not streaming & set(served.workers())


def test_the_live_page_says_the_database_is_unavailable_and_catches_up(page_on, tmp_path):
    with private_postgres() as database:
        upgrade(database.url)
        add_clinician(database.url)
        with attune_serve(database.url, tmp_path, workers=2) as served:
            with httpx.Client(base_url=served.url, timeout=30) as api:
                clinician = sign_in(api)
                session_id, token = live_session(api, clinician, "P-UI-DB")
            page = page_on(served)
            open_live_page(page, session_id)
            pencil(served.url, session_id, token, 0)
            expect(page.locator("#exercise-total")).to_have_text("1")

            database.stop()
            badge = page.locator(".state-badge")
            expect(badge).to_have_text("Database unavailable", timeout=WAIT_MS)
            banner = page.get_by_role("alert").filter(has_text="Database unavailable, retrying")
            expect(banner).to_be_visible()
            expect(page.get_by_role("button", name="Pause")).to_be_disabled()

            database.start()
            pencil(served.url, session_id, token, 1)
            expect(page.locator("#exercise-total")).to_have_text("2", timeout=WAIT_MS)
            expect(badge).to_have_text("Running", timeout=WAIT_MS)
            expect(banner).to_be_hidden()

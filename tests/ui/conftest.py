"""Browser tests: the real server on a loopback port, Debian's Chromium, no console errors."""

from __future__ import annotations

import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from harness import (
    CHROMIUM_ARGS,
    HOST,
    LAPTOP,
    LiveServer,
    add_clinician,
    chromium,
    free_port,
    sqlite_settings,
)
from playwright.sync_api import (
    Browser,
    ConsoleMessage,
    Error,
    Page,
    Playwright,
    expect,
)

expect.set_options(timeout=5000)


@pytest.fixture(scope="session")
def browser(playwright: Playwright) -> Iterator[Browser]:
    launched = playwright.chromium.launch(executable_path=chromium(), args=CHROMIUM_ARGS)
    yield launched
    launched.close()


@pytest.fixture(scope="session")
def port() -> int:
    """One free loopback port for every test's server: the same origin lets the browser keep
    plotly.js (3.5 MB) compiled in its cache from one test to the next."""
    return free_port()


@pytest.fixture(scope="session")
def shared_page(browser: Browser, port: int) -> Iterator[Page]:
    """One browser page per worker: it keeps plotly.js (3.5 MB) compiled from test to test,
    which saves a second a test; each test starts it signed out, on a blank page."""
    context = browser.new_context(viewport=LAPTOP, base_url=f"http://{HOST}:{port}")
    page = context.new_page()
    yield page
    context.close()


@pytest.fixture
def server(tmp_path: Path, sqlite_template: Path, port: int) -> Iterator[LiveServer]:
    """The app on a loopback port over a migrated SQLite copy, with a clinician; its log in a file.

    A test fails if the server logged an error (a 500 is a bug even if the page coped).
    """
    database = tmp_path / "attune.db"
    shutil.copy(sqlite_template, database)
    settings = sqlite_settings(database, tmp_path)
    add_clinician(settings)
    live = LiveServer(settings, tmp_path / "server.log", port=port)
    live.start()
    yield live
    live.stop()
    log = live.log()
    assert "Traceback" not in log and " ERROR " not in log, f"the server logged an error:\n{log}"


@pytest.fixture
def api(server: LiveServer) -> Iterator[httpx.Client]:
    """The clinician's API client, for making data and driving simulated sessions."""
    client = server.client()
    yield client
    client.close()


class Console:
    """Console errors and page errors of a test's page; allow() the ones a test provokes."""

    def __init__(self) -> None:
        self.errors: list[str] = []
        self.allowed: list[re.Pattern[str]] = []

    def allow(self, pattern: str) -> None:
        """E.g. allow('status of 409'): the browser logs every failed request it makes."""
        self.allowed.append(re.compile(pattern))

    def unexpected(self) -> list[str]:
        return [e for e in self.errors if not any(p.search(e) for p in self.allowed)]


@pytest.fixture
def console() -> Console:
    return Console()


@pytest.fixture
def page(shared_page: Page, server: LiveServer, console: Console) -> Iterator[Page]:
    """The page, signed out at laptop size; the test fails on any console or uncaught error."""
    page = shared_page
    page.context.clear_cookies()
    # An earlier test's server may have had this port (so this origin): its storage goes too.
    page.goto(f"{server.url}/favicon.svg")
    page.evaluate("localStorage.clear()")
    page.set_viewport_size(LAPTOP)

    def on_console(message: ConsoleMessage) -> None:
        if message.type == "error":
            console.errors.append(message.text)

    def on_error(error: Error) -> None:
        console.errors.append(f"uncaught: {error}")

    page.on("console", on_console)
    page.on("pageerror", on_error)
    try:
        yield page
    finally:
        if page.url.startswith(server.url):
            page.evaluate("localStorage.clear()")  # the next test starts signed out
        page.goto("about:blank")  # closes the event stream before the server stops
        page.remove_listener("console", on_console)
        page.remove_listener("pageerror", on_error)
    unexpected = console.unexpected()
    assert not unexpected, f"browser console errors: {unexpected}\nserver log:\n{server.log()}"

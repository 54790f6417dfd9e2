"""Signing in and out of the dashboard, by keyboard too."""

from __future__ import annotations

from harness import PASSWORD, USERNAME, sign_in, unlabelled
from playwright.sync_api import Page, expect


def test_wrong_password_is_said_next_to_the_password_then_signing_in_and_out(page: Page, console):
    console.allow(r"status of 401")  # the wrong password, on purpose
    page.goto("/")
    expect(page.get_by_role("heading", name="Attune")).to_be_visible()
    assert unlabelled(page) == []
    # Keyboard only: the username field has focus; Tab to the password, Enter submits.
    expect(page.get_by_label("Username")).to_be_focused()
    page.keyboard.type(USERNAME)
    page.keyboard.press("Tab")
    page.keyboard.type("not-the-password")
    page.keyboard.press("Enter")
    password = page.get_by_label("Password")
    expect(password).to_have_attribute("aria-invalid", "true")
    expect(page.locator(f"#{password.get_attribute('id')}-error")).to_contain_text(
        "wrong username or password"
    )
    password.fill(PASSWORD)
    page.keyboard.press("Enter")
    expect(page.get_by_role("heading", name="Sessions", exact=True)).to_be_visible()
    expect(page.get_by_text(f"Signed in as {USERNAME}")).to_be_visible()

    # The sign-in is the cookie: a reload stays signed in.
    page.reload()
    expect(page.get_by_role("heading", name="Sessions", exact=True)).to_be_visible()

    page.get_by_role("button", name="Sign out").click()
    expect(page.get_by_text("You are signed out.")).to_be_visible()
    page.reload()
    expect(page.get_by_label("Username")).to_be_visible()
    # The cookie is gone: the API refuses the browser now.
    status = page.evaluate("fetch('/api/auth/me').then(r => r.status)")
    assert status == 401


def test_a_deep_link_asks_to_sign_in_then_opens_the_page(page: Page):
    page.goto("/#/patients")
    page.get_by_label("Username").fill(USERNAME)
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("heading", name="Patients", exact=True)).to_be_visible()


def test_sign_in_helper(page: Page):
    sign_in(page)
    expect(page.get_by_role("link", name="Sessions")).to_have_attribute("aria-current", "page")

"""The account page (a new password, an authenticator app), the code at sign-in, the audit page."""

from __future__ import annotations

import time

import pyotp
from harness import PASSWORD, USERNAME, assert_accessible, sign_in, unlabelled
from playwright.sync_api import Page, expect

from app.accounts.service import create_clinician
from app.db import make_engine, make_sessionmaker


def test_enrolling_an_authenticator_then_signing_in_with_its_code(page: Page, console):
    console.allow(r"status of 401")  # the sign-in that asks for the code
    console.allow(r"status of 422")  # the wrong first code, on purpose
    sign_in(page)
    page.get_by_role("link", name="Account").click()
    expect(page.get_by_role("heading", name="Your account")).to_be_visible()
    page.get_by_role("button", name="Set up an authenticator app").click()
    secret = page.locator("code.secret").inner_text()
    code = page.get_by_label("Code")
    expect(code).to_be_focused()
    code.fill("000000")
    page.get_by_role("button", name="Turn on").click()
    expect(code).to_have_attribute("aria-invalid", "true")
    # The step before now is still accepted (clock drift), so now's code is left for sign-in.
    code.fill(pyotp.TOTP(secret).at(time.time() - 30))
    page.get_by_role("button", name="Turn on").click()
    expect(page.get_by_role("button", name="Turn off")).to_be_visible()
    assert unlabelled(page) == []
    assert_accessible(page)

    page.get_by_role("button", name="Sign out").click()
    page.get_by_label("Username").fill(USERNAME)
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Sign in").click()
    asked = page.get_by_label("Code from your authenticator app")
    expect(asked).to_be_focused()
    asked.fill(pyotp.TOTP(secret).now())
    page.keyboard.press("Enter")
    # Back where the sign-out left: the account page, the authenticator on.
    expect(page.get_by_role("button", name="Turn off")).to_be_visible()


def test_changing_the_password_says_what_is_wrong_then_that_it_worked(page: Page, console):
    console.allow(r"status of 403")  # the wrong current password, on purpose
    sign_in(page)
    page.goto("/#/account")
    current = page.get_by_label("Current password")
    current.fill("not-the-password")
    page.get_by_label("New password", exact=True).fill("a-new-long-passphrase")
    page.get_by_label("New password again").fill("a-new-long-passphrase")
    page.get_by_role("button", name="Change password").click()
    expect(page.locator(f"#{current.get_attribute('id')}-error")).to_contain_text(
        "the current password is wrong"
    )
    current.fill(PASSWORD)
    page.get_by_role("button", name="Change password").click()
    expect(page.get_by_role("status")).to_contain_text("Password changed")


def test_an_admin_reads_the_audit_log_and_a_clinician_has_no_link_to_it(page: Page, server):
    sign_in(page)
    expect(page.get_by_role("link", name="Audit")).to_be_hidden()
    page.get_by_role("button", name="Sign out").click()
    engine = make_engine(server.settings.resolved_database_url)
    with make_sessionmaker(engine)() as db, db.begin():
        create_clinician(db, username="root", password=PASSWORD, role="admin")
    engine.dispose()
    sign_in(page, "root")
    page.get_by_role("link", name="Audit").click()
    expect(page.get_by_role("heading", name="Audit log")).to_be_visible()
    expect(page.get_by_text("Chain intact: 3 entries")).to_be_visible()
    rows = page.locator("tbody tr")
    expect(rows).to_have_count(3)
    expect(rows.first).to_contain_text("root")
    expect(rows.nth(1)).to_contain_text("sign_out")
    # Three entries are one page: no button offers older ones (a button's display once beat
    # its hidden attribute).
    expect(page.get_by_role("button", name="Older entries")).to_be_hidden()
    assert_accessible(page)

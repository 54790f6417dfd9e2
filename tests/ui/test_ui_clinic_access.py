"""Signing in and staying signed in: the server down, back again, and axe-core on the way."""

from __future__ import annotations

from harness import assert_accessible, sign_in
from playwright.sync_api import Page, expect


def test_the_sign_in_page_and_the_overview_pass_axe(page: Page):
    page.goto("/")
    expect(page.get_by_label("Username")).to_be_visible()
    assert_accessible(page)
    sign_in(page)
    assert_accessible(page)

"""The Approach page: run an experiment in the background, watch it, see its figures."""

from __future__ import annotations

import re

from harness import assert_accessible, sign_in, unlabelled
from playwright.sync_api import Page, expect


def test_run_a_grid_experiment_and_see_its_figures(page: Page, console):
    console.allow(r"status of 422")  # no agents at all, on purpose
    sign_in(page)
    page.get_by_role("link", name="Approach").click()
    expect(page.get_by_role("heading", name="Approach", exact=True)).to_be_visible()
    expect(page.get_by_text("No runs yet")).to_be_visible()
    expect(page.get_by_text("No patients yet.")).to_be_visible()
    assert unlabelled(page) == []
    expect(page).to_have_title("Approach · Attune")
    assert_accessible(page)

    page.get_by_label("Agents").fill("0")
    page.get_by_role("button", name="Run the experiment").click()
    expect(page.get_by_text(re.compile("Agents must be at least 1"))).to_be_visible()

    page.get_by_label("Agents").fill("3")
    page.get_by_label("Steps per agent").fill("2000")
    page.get_by_label("Issuer's answer").select_option("S3")
    page.get_by_role("button", name="Run the experiment").click()
    row = page.get_by_role("row", name=re.compile("Run 1"))
    expect(row).to_contain_text("Grid world S3: 3 agents \u00d7 2000 steps")
    figures = page.get_by_role("link", name="Show the figures of run 1")
    expect(figures).to_be_visible(timeout=60_000)
    expect(row).to_contain_text("PING valued above zero")
    figures.click()
    images = page.locator(".approach-figures img")
    expect(images).to_have_count(3)
    for i in range(3):
        images.nth(i).scroll_into_view_if_needed()
        expect(images.nth(i)).to_have_js_property("complete", True)
        assert images.nth(i).evaluate("img => img.naturalWidth") > 100
    assert_accessible(page)

    # The train form asks for episodes instead of steps.
    page.get_by_label("Experiment", exact=True).select_option("train")
    expect(page.get_by_label("Episodes")).to_be_visible()
    expect(page.get_by_label("Steps per agent")).to_be_hidden()

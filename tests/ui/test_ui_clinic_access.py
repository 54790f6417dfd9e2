"""Signing in and staying signed in while the server is away; axe-core on the way."""

from __future__ import annotations

from harness import USERNAME, assert_accessible, sign_in
from playwright.sync_api import Page, expect


def test_a_tab_opened_while_the_server_is_down_says_so_then_lets_the_clinician_sign_in(
    page: Page, console
):
    console.allow(r"net::ERR_")  # the requests the page makes while the server is away
    page.route("**/api/**", lambda route: route.abort())
    page.goto("/")
    expect(page.get_by_role("heading", name="The server cannot be reached")).to_be_visible()
    expect(page.get_by_label("Username")).to_have_count(0)
    expect(page).to_have_title("Server unreachable · Attune")
    assert_accessible(page)

    page.unroute("**/api/**")
    page.get_by_role("button", name="Try again now").click()
    expect(page.get_by_label("Username")).to_be_visible()
    expect(page).to_have_title("Sign in · Attune")
    assert_accessible(page)
    sign_in(page)
    expect(page).to_have_title("Sessions · Attune")
    assert_accessible(page)


def test_a_reload_while_the_server_is_down_keeps_the_sign_in_and_the_page(page: Page, console):
    console.allow(r"net::ERR_")
    sign_in(page)
    page.get_by_role("link", name="Patients").click()
    expect(page).to_have_title("Patients · Attune")

    page.route("**/api/**", lambda route: route.abort())
    page.reload()
    expect(page.get_by_role("heading", name="The server cannot be reached")).to_be_visible()

    # The server is back: the page opens again by itself, where it was, still signed in.
    page.unroute("**/api/**")
    expect(page.get_by_role("heading", name="Patients", exact=True)).to_be_visible(timeout=10_000)
    expect(page.get_by_text(f"Signed in as {USERNAME}")).to_be_visible()
    page.reload()
    expect(page.get_by_role("heading", name="Patients", exact=True)).to_be_visible()
    expect(page.get_by_label("Username")).to_have_count(0)


def contrast(a: list[float], b: list[float]) -> float:
    """WCAG contrast ratio of two sRGB colours given as 0-255 channels."""

    def luminance(rgb: list[float]) -> float:
        c = [x / 255 for x in rgb]
        c = [x / 12.92 if x <= 0.03928 else ((x + 0.055) / 1.055) ** 2.4 for x in c]
        return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]

    light, dark = sorted((luminance(a), luminance(b)), reverse=True)
    return (light + 0.05) / (dark + 0.05)


RING = """el => {
    const rgb = (css) => css.match(/[\\d.]+/g).slice(0, 3).map(Number);
    const clear = (e) => getComputedStyle(e).backgroundColor === 'rgba(0, 0, 0, 0)';
    let behind = el.parentElement;
    while (clear(behind)) behind = behind.parentElement;
    const style = getComputedStyle(el);
    return {style: style.outlineStyle, width: parseFloat(style.outlineWidth),
            ring: rgb(style.outlineColor), behind: rgb(getComputedStyle(behind).backgroundColor)};
}"""


def test_the_keyboard_focus_ring_stands_out_3_to_1_in_the_top_bar_and_on_the_page(page: Page):
    sign_in(page)
    page.keyboard.press("Tab")  # from here on the browser shows the keyboard's focus ring
    for target in (page.get_by_role("link", name="Patients"), page.locator("main a").first):
        target.focus()
        ring = target.evaluate(RING)
        assert ring["style"] != "none" and ring["width"] >= 2, ring
        assert contrast(ring["ring"], ring["behind"]) >= 3, ring

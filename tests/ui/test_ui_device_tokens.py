"""A clinician whose scale token is lost issues a new one from the live page, shown once."""

from __future__ import annotations

from datetime import timedelta

from harness import STREAM_TIMEOUT_MS, assert_accessible, running_session, sign_in
from playwright.sync_api import Page, expect


def post_event(api, session: dict, token: str, key: str, at) -> int:
    answer = api.post(
        f"/api/sessions/{session['id']}/exercise-events",
        json={"events": [{"id": key, "occurred_at": at.isoformat()}]},
        headers={"Authorization": f"Bearer {token}"},
    )
    return answer.status_code


def test_a_new_scale_token_after_a_confirmation_replaces_the_old_one(page: Page, api):
    session, start = running_session(api, "P-TOKEN")
    sign_in(page)
    page.goto(f"/#/sessions/{session['id']}")
    page.get_by_text("Advanced: device tokens").click()
    page.get_by_role("button", name="New scale token").click()
    # Nothing changes before the clinician confirms; "Keep the token" goes back.
    page.get_by_role("button", name="Keep the token").click()
    assert post_event(api, session, session["scale_token"], "a", start) == 200
    page.get_by_role("button", name="New scale token").click()
    expect(page.get_by_role("group", name="Issue a new scale token?", exact=False)).to_be_visible()
    page.get_by_role("button", name="Yes, issue a new token").click()
    shown = page.locator("input[name=new-scale-token]")
    expect(shown).to_be_visible(timeout=STREAM_TIMEOUT_MS)
    token = shown.input_value()
    expect(page.get_by_text("New scale token, shown only now")).to_be_visible()
    command = page.locator("textarea[name=new-scale-command]").input_value()
    assert f"--session {session['id']} --token {token}" in command
    assert_accessible(page)
    # The old token is refused at once; the new one counts.
    later = start + timedelta(seconds=2)
    assert post_event(api, session, session["scale_token"], "b", later) == 403
    assert post_event(api, session, token, "b", later) == 200
    expect(page.locator("#exercise-total")).to_have_text("2", timeout=STREAM_TIMEOUT_MS)

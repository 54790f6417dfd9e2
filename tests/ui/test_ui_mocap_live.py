"""The live page of a session scored by motion capture (Mitsunaga 2008): its behaviours and their
rewards instead of exercises, its bridge once the session has ended, and the patient's header."""

from __future__ import annotations

from harness import add_patient, create_session, sign_in
from playwright.sync_api import Page, expect
from test_ui_continuous_session import started_with_poses
from test_ui_live_session import chart


def test_a_mocap_session_shows_its_behaviours_rewards_not_exercises(page: Page, server, api):
    patient = add_patient(api, "P-STILL", "extrovert")
    session = create_session(
        api, patient["id"], protocol="mitsunaga-proxemics", learner="pgrl", settings={"seed": 3}
    )
    sid = session["id"]
    mocap = {"Authorization": f"Bearer {session['mocap_token']}"}
    at = started_with_poses(api, session, seconds=65)
    health = {"status": "ok", "problems": [], "spool": 0, "held": 0, "frames_read": 3900}
    api.post(
        f"/api/sessions/{sid}/mocap-health",
        json={**health, "frames_refused": 0, "seconds_since_frame": 0.1},
        headers=mocap,
    ).raise_for_status()
    scored = api.get(f"/api/sessions/{sid}/timeline").json()["windows"]
    assert len(scored) >= 5 and {round(w["reward"]) for w in scored} == {500}

    sign_in(page)
    page.goto(f"/#/sessions/{sid}")
    card = page.locator(".card.exercises")
    expect(card.get_by_role("heading")).to_have_text("Behaviours")
    expect(card).to_contain_text(
        f"{len(scored)} behaviours scored; the last: R = 500 (movement 0 mm, gaze 1.00)."
    )
    expect(card.locator("#exercise-total")).to_be_hidden()
    expect(page.locator(".card.adaptation")).to_contain_text(
        f"{len(scored)} behaviours learnt from."
    )

    # The bars under the behaviour are the rewards, on an axis that says so.
    bars = next(t for t in chart(page, "policy-chart") if t["name"] == "reward per behaviour")
    assert bars["y"] == [w["reward"] for w in scored]
    assert not any(t["name"] == "exercises per window" for t in chart(page, "policy-chart"))
    title = page.evaluate("document.getElementById('policy-chart').layout.yaxis.title.text")
    assert title == "reward R"
    page.locator(".behaviour-chart").get_by_text("Show as a table").click()
    head = page.locator(".behaviour-chart thead th").all_text_contents()
    assert head[0] == "Behaviour" and "Reward R" in head and "Exercises" not in head
    expect(page.locator(".behaviour-chart tbody tr").first).to_contain_text("500")

    # Only motion capture's bridge: this session has no scale.
    expect(page.locator(".mocap-health")).to_contain_text("Motion-capture bridge: Working")
    expect(page.locator(".scale-health")).to_be_hidden()
    assert api.post(f"/api/sessions/{sid}/clock", json={"now": at(70)}).status_code == 200
    page.get_by_role("button", name="Stop session").click()
    page.get_by_role("button", name="Yes, stop").click()
    expect(page.locator(".badge.status-finished")).to_be_visible()
    box = page.locator(".mocap-health")
    expect(box).to_contain_text("Motion-capture bridge: No longer needed")
    expect(box).not_to_contain_text("Working")

    # The patient's header counts their one session in the singular.
    page.goto(f"/#/patients/{patient['id']}")
    expect(page.get_by_text("· 1 session", exact=False)).to_be_visible()
    expect(page.get_by_text("session(s)")).to_have_count(0)

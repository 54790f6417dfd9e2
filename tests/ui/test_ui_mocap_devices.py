"""Motion capture on the live page: its bridge's state, and the frames it holds for a decision."""

from __future__ import annotations

import os
from datetime import timedelta

from harness import add_patient, create_session, report_devices, sign_in
from playwright.sync_api import Page, expect

from app.db import utcnow


def _live_proxemics(api) -> tuple[dict, dict]:
    """A started live mitsunaga-proxemics session and its mocap token's header."""
    patient = add_patient(api, "P-MOCAP", "introvert")
    session = create_session(
        api, patient["id"], protocol="mitsunaga-proxemics", learner="pgrl", clock="live",
        settings={"seed": 4},
    )  # fmt: skip
    api.post(f"/api/sessions/{session['id']}/start").raise_for_status()
    return session, {"Authorization": f"Bearer {session['mocap_token']}"}


def _held(key: str, seconds: float, cause: str) -> dict:
    first = utcnow() - timedelta(seconds=seconds)
    return {
        "id": key,
        "occurred_at": first.isoformat(),
        "last_at": (first + timedelta(seconds=0.5)).isoformat(),
        "frames": 30,
        "reason": f"30 frame(s) of batch {key}-0: {cause}",
    }


def test_the_mocap_bridge_and_its_held_frames_on_the_live_page(page: Page, server, api, tmp_path):
    session, mocap = _live_proxemics(api)
    sid = session["id"]
    report_devices(api, session)
    sign_in(page)
    page.goto(f"/#/sessions/{sid}")
    expect(page.locator(".live-page")).to_have_attribute("data-connection", "live")
    line = page.locator(".readiness [data-device='mocap']")
    expect(line).to_contain_text("Not connected")
    expect(page.get_by_text("No report from the motion-capture bridge yet.")).to_be_visible()

    health = {"status": "warning", "problems": ["60 frame(s) in 2 batch(es) held for a clinician"]}
    health |= {"spool": 3, "held": 2, "frames_read": 1800, "frames_refused": 60}
    api.post(
        f"/api/sessions/{sid}/mocap-health",
        json={**health, "seconds_since_frame": 0.2},
        headers=mocap,
    ).raise_for_status()
    late = "late: its behaviour closed (frames are taken until 2 s after their behaviour's end)"
    batches = [_held("mocap-ab-7", 40, late), _held("mocap-ab-8", 39.5, late)]
    api.post(
        f"/api/sessions/{sid}/held-frames", json={"batches": batches}, headers=mocap
    ).raise_for_status()

    # Both arrive over the stream: no reload.
    box = page.locator(".mocap-health")
    expect(box).to_contain_text("Motion-capture bridge: Warning")
    expect(box).to_contain_text("60 of 1800")
    expect(box).to_contain_text("3 batches")
    expect(box).to_contain_text("held for a clinician")
    expect(line).to_contain_text("Ready")
    rows = page.locator(".held-events li")
    expect(rows).to_have_count(1)  # one row per cause: the two batches together
    expect(rows.first).to_contain_text("60 frames from")
    expect(rows.first).to_contain_text("(2 batches): late: its behaviour closed")
    expect(page.get_by_text("Motion-capture frames not used")).to_be_visible()
    expect(rows.first.get_by_role("button", name="Count it")).to_have_count(0)
    page.locator(".card.devices").screenshot(path=os.environ.get("MOCAP_SHOT", tmp_path / "m.png"))

    rows.first.get_by_role("button", name="Discard").click()
    expect(page.get_by_text("Motion-capture frames not used")).to_be_hidden()
    decided = {e["id"]: e["status"] for e in api.get(f"/api/sessions/{sid}/held-events").json()}
    assert decided == {"mocap-ab-7": "discarded", "mocap-ab-8": "discarded"}

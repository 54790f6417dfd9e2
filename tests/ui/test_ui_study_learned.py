"""The study view for a continuous protocol: each participant's learned value against the
preference and acceptable interval they stated (Mitsunaga 2008 Fig. 4-5)."""

from __future__ import annotations

from harness import add_patient, assert_accessible, finished_proxemics_session, sign_in
from playwright.sync_api import Page, expect

from app.simulation.proxemics_participant import builtin_cohort


def test_study_view_draws_learned_against_preferred_per_participant(page: Page, api, tmp_path):
    participants = builtin_cohort()[1][:3]
    timelines = {}
    for i, participant in enumerate(participants):
        patient = add_patient(api, participant.code, "introvert")
        session = finished_proxemics_session(api, patient["id"], participant, seed=30 + i)
        timelines[participant.code] = api.get(f"/api/sessions/{session['id']}/timeline").json()
    sign_in(page)
    page.goto("/#/study?protocol=mitsunaga-proxemics")
    page.get_by_label("Parameter").select_option("intimate_distance")
    section = page.locator("section[data-section=learned]")
    expect(section.get_by_role("heading")).to_have_text(
        "Intimate distance: learned against preferred (3)"
    )
    page.wait_for_function("document.getElementById('study-learned')?.data !== undefined")
    traces = page.evaluate(
        """document.getElementById('study-learned').data.map(t => ({
            name: t.name, x: Array.from(t.x), y: Array.from(t.y),
            base: t.base ? Array.from(t.base) : null }))"""
    )
    band, cross, dots = traces
    codes = [p.code for p in participants]
    assert [t["name"] for t in traces] == [
        "Acceptable interval",
        "Stated preference",
        "Learned (mean of the last quarter)",
    ]
    assert band["y"] == codes and cross["y"] == codes and dots["y"] == codes
    assert band["base"] == [p.acceptable["intimate_distance"][0] for p in participants]
    widths = [
        round(high - low, 9)
        for low, high in (p.acceptable["intimate_distance"] for p in participants)
    ]
    assert [round(w, 9) for w in band["x"]] == widths
    assert cross["x"] == [p.preferred["intimate_distance"] for p in participants]
    learned = [timelines[c]["learned"]["intimate_distance"] for c in codes]
    assert dots["x"] == learned
    # The table says the same, and how many learned values are acceptable.
    rows = section.locator("tbody tr")
    expect(rows).to_have_count(3)
    inside = sum(
        p.within("intimate_distance", v) for p, v in zip(participants, learned, strict=True)
    )
    expect(section).to_contain_text(f"Learned within the acceptable interval for {inside} of 3.")
    for row, participant, value in zip(rows.all(), participants, learned, strict=True):
        expect(row).to_contain_text(f"{value:.2f} m")
        expect(row).to_contain_text(
            "yes" if participant.within("intimate_distance", value) else "no"
        )
    section.screenshot(path=str(tmp_path / "study-learned.png"))
    assert_accessible(page)
    # A parameter without a unit: the same section, for the gaze-meeting ratio.
    page.get_by_label("Parameter").select_option("gaze_meeting_ratio")
    expect(section.get_by_role("heading")).to_have_text(
        "Gaze-meeting ratio: learned against preferred (3)"
    )

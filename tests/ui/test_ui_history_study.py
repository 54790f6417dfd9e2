"""A patient's sessions over time, a new session from where the last ended, and the study view."""

from __future__ import annotations

import re

from harness import add_patient, assert_accessible, finished_session, sign_in, unlabelled
from playwright.sync_api import Page, expect


def levels(behaviour: list[dict]) -> dict[str, int]:
    return {p["name"]: p["level"] for p in behaviour}


def test_history_shows_each_session_and_starts_the_next_from_where_the_last_ended(page: Page, api):
    patient = add_patient(api, "P-HIST", "introvert")
    first = finished_session(api, patient["id"], seed=3)
    last = finished_session(api, patient["id"], seed=4)
    sign_in(page)
    page.goto(f"/#/patients/{patient['id']}")
    rows = page.locator("table tbody tr")
    expect(rows).to_have_count(2)
    for row, session in zip(rows.all(), (last, first), strict=True):
        expect(row).to_contain_text(f"Session {session['id']}")
        expect(row).to_contain_text(str(session["exercise_total"]))
        expect(row).to_contain_text(", ".join(p["label"] for p in session["behaviour"]))
    page.wait_for_function("document.getElementById('history-chart').data !== undefined")
    drawn = page.evaluate("Array.from(document.getElementById('history-chart').data[0].y)")
    assert drawn == [first["exercise_total"], last["exercise_total"]]
    expect(page).to_have_title("Patient P-HIST · Attune")
    assert_accessible(page)

    start_here = f"Start from here: a new session from where session {last['id']} ended"
    page.get_by_role("link", name=start_here).click()
    expect(page.get_by_text(f"Starting from where session {last['id']} ended")).to_be_visible()
    assert unlabelled(page) == []
    ended = levels(last["behaviour"])
    for name, level in ended.items():
        select = page.locator(f'select[data-parameter="{name}"]')
        expect(select).to_have_value(str(level))
    page.get_by_role("button", name="Create session").click()
    expect(page.get_by_text("Shown only now")).to_be_visible()
    new_id = int(re.search(r"Session (\d+) is ready", page.locator("h2").first.inner_text())[1])
    created = api.get(f"/api/sessions/{new_id}/events").json()[0]
    assert created["type"] == "created"
    names = [p["name"] for p in last["behaviour"]]
    assert created["data"]["learner_options"]["start"] == [ended[n] for n in names]
    assert created["data"]["protocol"] == last["protocol"]


def test_study_view_bars_per_participant_with_each_stated_preference(page: Page, api):
    sessions = {}
    for i, (code, personality) in enumerate(
        [("S-01", "extrovert"), ("S-02", "extrovert"), ("S-03", "introvert")]
    ):
        patient = add_patient(api, code, personality)
        sessions[code] = finished_session(api, patient["id"], seed=20 + i)
    add_patient(api, "S-04", "introvert")  # no session yet: not a participant
    sign_in(page)
    page.get_by_role("link", name="Study").click()
    assert unlabelled(page) == []
    expect(page.locator(".patient-group input[type=checkbox]")).to_have_count(3)
    page.wait_for_function("document.getElementById('study-extrovert')?.data !== undefined")
    page.wait_for_function("document.getElementById('study-introvert')?.data !== undefined")
    traces = page.evaluate(
        """document.getElementById('study-extrovert').data.map(t => ({
            name: t.name, x: Array.from(t.x), y: Array.from(t.y),
            symbol: t.marker.symbol }))"""
    )
    # Four styles for the extroverts (Tapus 2008 Table II), then the crosses.
    assert [t["name"] for t in traces] == [
        "Coach-like",
        "Very challenging",
        "Stimulating",
        "Encouragement-based",
        "Stated preference",
    ]
    cross = traces[-1]
    assert cross["symbol"] == "x" and len(cross["x"]) == 2
    for i, code in enumerate(["S-01", "S-02"]):
        preferred = sessions[code]["survey"]["preferred"]["style"]
        bar = traces[preferred - 1]
        assert cross["x"][i] == bar["x"][i]  # the cross sits on the preferred style's bar
        assert cross["y"][i] == bar["y"][i]
        assert round(sum(t["y"][i] for t in traces[:4])) == 100
    table = page.locator("section", has=page.locator("#study-extrovert")).locator("tbody tr")
    expect(table).to_have_count(2)

    # Another parameter, and fewer participants.
    page.get_by_label("Parameter").select_option("distance")
    expect(page.get_by_role("heading", name="Interaction distance: extroverts (2)")).to_be_visible()
    page.get_by_label(re.compile("^S-02")).uncheck()
    expect(page.get_by_role("heading", name="Interaction distance: extroverts (1)")).to_be_visible()

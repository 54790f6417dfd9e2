"""A session of continuous parameters in the browser (Mitsunaga 2008): traces, a number set by
hand, a survey of values, histograms over step-wide bins."""

from __future__ import annotations

import re
from collections.abc import Callable
from datetime import datetime, timedelta

from harness import LAPTOP, TABLET, add_patient, create_session, sign_in, unlabelled
from playwright.sync_api import Page, expect
from test_ui_live_session import chart


def started_with_poses(api, session: dict, seconds: int) -> Callable[[float], str]:
    """Start ``session`` at a fixed time and post ``seconds`` of a person standing still and
    looking at the robot (R = 500 per behaviour); returns session seconds -> ISO time."""
    start = datetime(2025, 3, 3, 9, 0).astimezone()

    def at(t: float) -> str:
        return (start + timedelta(seconds=t)).isoformat()

    assert api.post(f"/api/sessions/{session['id']}/start", json={"at": at(0)}).status_code == 200
    # At 5 Hz: the server keeps 5 Hz anyway.
    still = {"x": 0.0, "y": 0.0, "heading": 0.0}
    robot = {"x": 1000.0, "y": 0.0, "heading": 3.14}
    samples = [{"t": at(k / 5), "human": still, "robot": robot} for k in range(5 * seconds)]
    posted = api.post(
        f"/api/sessions/{session['id']}/pose-samples",
        json={"batch_id": f"first-{seconds}-s", "samples": samples},
        headers={"Authorization": f"Bearer {session['mocap_token']}"},
    )
    assert posted.status_code == 200 and posted.json()["points"] == 5 * seconds, posted.text
    return at


def test_override_survey_and_charts_of_a_continuous_session(page: Page, server, api):
    patient = add_patient(api, "P-PROX", "introvert")
    session = create_session(
        api, patient["id"], protocol="mitsunaga-proxemics", learner="pgrl", settings={"seed": 4}
    )
    sid = session["id"]
    at = started_with_poses(api, session, seconds=95)

    sign_in(page)
    page.goto(f"/#/sessions/{sid}")
    expect(page.locator(".badge.status-running")).to_be_visible()
    assert unlabelled(page) == []

    # Each continuous parameter is a trace through its behaviours, on an axis of its unit.
    segments = api.get(f"/api/sessions/{sid}/timeline").json()["segments"]
    line = next(t for t in chart(page, "policy-chart") if t["name"] == "Social distance")
    assert line["y"] == [s["behaviour"]["social_distance"] for s in segments]
    assert len(set(line["y"])) > 1  # the trials moved it
    # Six parameters in one chart: each row as tall as an ordinal one's, its labels apart.
    rows = row_heights(page, "policy-chart")
    assert len(rows) == 7 and all(px >= 60 for title, px in rows.items() if title != "Your actions")
    assert overlapping_ticks(page, "policy-chart") == []
    # Its time-per-level note speaks of ranges of values, not Tapus's levels.
    expect(page.get_by_text("Share of session time in each step-wide range")).to_be_visible()

    # Set by hand: a number in metres, not a level.
    page.get_by_label("Set by hand", exact=True).select_option("social_distance")
    value = page.get_by_label("Value (m)")
    assert value.get_attribute("type") == "number"
    value.fill("1.9")
    page.get_by_role("button", name="Set", exact=True).click()
    card = page.locator('.behaviour .param[data-parameter="social_distance"] dd')
    expect(card).to_have_text("1.90 m")
    expect(page.locator(".log")).to_contain_text("Set by hand: social_distance 1.90 m")
    robot = {
        p["name"]: p for p in api.get(f"/api/sessions/{sid}/robot-command").json()["parameters"]
    }
    assert robot["social_distance"]["value"] == 1.9
    # Out of bounds: the browser holds the form back (the input carries the bounds).
    value = page.get_by_label("Value (m)")
    value.fill("5")
    page.get_by_role("button", name="Set", exact=True).click()
    assert value.evaluate("el => el.validity.rangeOverflow") is True
    expect(card).to_have_text("1.90 m")
    page.get_by_role("button", name="Give control back to the learner").click()
    expect(page.locator(".tag")).not_to_have_text("Set by hand")

    assert api.post(f"/api/sessions/{sid}/clock", json={"now": at(200)}).status_code == 200
    # The page stops at the session's clock: it must have seen the clock move first.
    expect(page.get_by_text(re.compile(r"Session time 3:20 of 30:00"))).to_be_visible()
    # Behaviours after the last pose sample have no score, and the card says so.
    expect(page.locator(".card.exercises")).to_contain_text(
        "the last: not scored (no motion-capture samples)"
    )
    page.get_by_role("button", name="Stop session").click()
    page.get_by_role("button", name="Yes, stop").click()
    expect(page.locator(".badge.status-finished")).to_be_visible()

    # The survey asks for values in the parameters' units.
    preferred = {
        "Preferred intimate distance": "0.35",
        "Preferred personal distance": "0.65",
        "Preferred social distance": "1.3",
        "Preferred gaze-meeting ratio": "0.5",
        "Preferred waiting time": "0.6",
        "Preferred motion speed": "0.9",
    }
    for group, typed in preferred.items():
        page.get_by_role("group", name=group).get_by_role("spinbutton").first.fill(typed)
    social = page.get_by_role("group", name="Preferred social distance")
    social.get_by_label("acceptable from").fill("1.0")
    social.get_by_label("to", exact=True).fill("1.75")
    page.get_by_role("button", name="Save the survey").click()
    expect(page.locator(".survey-summary")).to_contain_text("1.30 m")
    survey = api.get(f"/api/sessions/{sid}").json()["survey"]
    assert survey["preferred"]["social_distance"] == 1.3
    assert survey["acceptable"] == {"social_distance": [1.0, 1.75]}
    # The policy chart shows the preference (dashed) and the acceptable band (Fig. 6-7).
    page.wait_for_function(
        "document.getElementById('policy-chart').layout.shapes"
        ".some(s => s.y0 === 1.0 && s.y1 === 1.75)"
    )
    shapes = page.evaluate("document.getElementById('policy-chart').layout.shapes")
    assert any(s["type"] == "line" and s["y0"] == 1.3 == s["y1"] for s in shapes)

    # Time per step-wide bin; the cross on the bin of the stated 1.3 m (1.30-1.45 m, the 6th).
    page.wait_for_function(
        "document.getElementById('hist-social_distance').data"
        ".some(t => t.name === 'Stated preference')"
    )
    drawn = chart(page, "hist-social_distance")
    bars = next(t for t in drawn if t["name"] == "time at level")
    cross = next(t for t in drawn if t["name"] == "Stated preference")
    assert len(bars["x"]) == 12 and round(sum(bars["y"])) == 100
    assert cross["x"] == [bars["x"][5]] and 1.30 < cross["x"][0] < 1.45
    assert cross["y"] == [bars["y"][5]]
    # Twelve bins under a third of the page: round values in metres, none over another, at a
    # laptop's width and a tablet's.
    for size in (LAPTOP, TABLET):
        page.set_viewport_size(size)
        page.wait_for_timeout(500)  # plotly redraws its axes on the resize
        for p in ("intimate_distance", "social_distance", "gaze_meeting_ratio", "motion_speed"):
            assert overlapping_ticks(page, f"hist-{p}", axis="x") == [], (size, p)
        ticks = page.locator("#hist-social_distance .xaxislayer-above text").all_text_contents()
        assert len(ticks) >= 3 and all(t.endswith(" m") for t in ticks), ticks
    row = page.locator(".histogram-cell", has=page.locator("#hist-social_distance"))
    row.get_by_text("Social distance as a table").click()
    expect(row.locator("tbody tr").nth(5)).to_contain_text("1.30\u20131.45 m")


def overlapping_ticks(page: Page, chart_id: str, axis: str = "y") -> list[str]:
    """Pairs of one axis's tick labels drawn over each other, as their texts."""
    return page.evaluate(
        """([id, axis]) => {
          const [start, end] = axis === "y" ? ["top", "bottom"] : ["left", "right"];
          const byAxis = {};
          for (const t of document.querySelectorAll(`#${id} .${axis}axislayer-above text`)) {
            const layer = t.parentNode.getAttribute("class");
            (byAxis[layer] = byAxis[layer] || []).push([t.textContent, t.getBoundingClientRect()]);
          }
          const clashes = [];
          for (const labels of Object.values(byAxis)) {
            labels.sort((a, b) => a[1][start] - b[1][start]);
            for (let k = 1; k < labels.length; k++) {
              const [[before, a], [after, b]] = [labels[k - 1], labels[k]];
              if (b[start] < a[end]) clashes.push(`${before} / ${after}`);
            }
          }
          return clashes;
        }""",
        [chart_id, axis],
    )


def row_heights(page: Page, chart_id: str) -> dict[str, float]:
    """Each parameter row of the behaviour chart: its height on screen in pixels, by title."""
    return page.evaluate(
        """(id) => {
          const full = document.getElementById(id)._fullLayout;
          const rows = {};
          for (const note of full.annotations) {
            const axis = note.yref.replace(" domain", "").replace("y", "yaxis");
            rows[note.text.replace(/<[^>]+>/g, "")] = full[axis]._length;
          }
          return rows;
        }""",
        chart_id,
    )

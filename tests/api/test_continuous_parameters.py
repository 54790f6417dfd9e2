"""A protocol of continuous parameters works everywhere an ordinal one does (Mitsunaga 2008)."""

from __future__ import annotations

import csv
import io
import itertools
import zipfile

from app.adaptation.mitsunaga import PARAMETERS

NAMES = [p.name for p in PARAMETERS]


def test_the_api_serves_what_a_client_needs_to_show_each_parameter(client, alice):
    protocols = {p["name"]: p for p in client.get("/api/protocols", headers=alice).json()}
    proxemics = protocols["mitsunaga-proxemics"]
    assert proxemics["window_seconds"] == 10 and proxemics["session_minutes"] == 30
    assert proxemics["learner_defaults"]["pgrl"]["perturbations"] == 10
    space = {p["name"]: p for p in proxemics["spaces"]["introvert"]}
    assert list(space) == NAMES
    personal = space["personal_distance"]
    assert personal["kind"] == "continuous" and personal["unit"] == "m"
    assert (personal["low"], personal["high"], personal["step"], personal["initial"]) == (
        0.35,
        1.55,
        0.15,
        0.8,
    )
    assert personal["trace"] == "line"
    assert personal["entry"]["input"] == "number"
    assert personal["entry"]["min"] == 0.35 and personal["entry"]["max"] == 1.55
    # Bins one epsilon wide, edge to edge, covering the bounds, labelled with the unit.
    bins = personal["bins"]
    assert bins[0]["low"] == 0.35 and bins[-1]["high"] == 1.55
    assert all(a["high"] == b["low"] for a, b in itertools.pairwise(bins))
    assert bins[0]["label"] == "0.35\u20130.50 m"
    assert len(bins) == 8
    low, high = space["gaze_meeting_ratio"]["axis"]["range"]
    assert low < 0 < 1 < high  # the bounds lie inside the chart's axis
    # An ordinal parameter goes through the same fields: its levels are its bins and choices.
    style = protocols["tapus-exp1"]["spaces"]["extrovert"][0]
    assert style["trace"] == "steps"
    assert [c["label"] for c in style["entry"]["choices"]] == style["labels"]
    assert [b["key"] for b in style["bins"]] == ["1", "2", "3", "4"]


def test_a_continuous_session_overrides_surveys_charts_and_exports(
    client, alice, make_patient, make_session
):
    s = make_session(
        make_patient(), protocol="mitsunaga-proxemics", learner="pgrl", clock="simulated",
        settings={"seed": 5},
    )  # fmt: skip
    settings = s.read()["settings"]
    assert settings["window_seconds"] == 10 and settings["session_minutes"] == 30
    assert settings["gate"] == "off"
    s.control("start", at=s.at(0))
    s.clock(95)
    summary = s.read()["learner_summary"]
    assert summary["trials_per_iteration"] == 10
    # Set by hand with a number in the parameter's unit; the robot does it at once.
    read = s.control("override", parameters={"social_distance": 1.9})
    social = next(p for p in read["behaviour"] if p["name"] == "social_distance")
    assert social["value"] == 1.9 and social["label"] == "1.90 m" and social["level"] is None
    command = {p["name"]: p for p in s.command()["parameters"]}
    assert command["social_distance"]["value"] == 1.9
    for bad, words in (({"social_distance": 3.0}, "outside"), ({"social_distance": "far"}, "")):
        response = client.post(s.url("/override"), headers=alice, json={"parameters": bad})
        assert response.status_code in (400, 422), response.text
        assert "social_distance" in response.text and words in response.text
    s.clock(130)
    assert client.delete(s.url("/override"), headers=alice).status_code == 200
    s.clock(300)
    s.control("stop", at=s.at(300))
    # The survey takes the patient's preferred values as numbers, within bounds.
    preferred = {
        "intimate_distance": 0.35,
        "personal_distance": 0.65,
        "social_distance": 1.3,
        "gaze_meeting_ratio": 0.5,
        "waiting_time": 0.6,
        "motion_speed": 0.9,
    }
    out = client.post(
        s.url("/survey"), headers=alice, json={"preferred": {**preferred, "motion_speed": 9}}
    )
    assert out.status_code in (400, 422) and "motion_speed" in out.text
    for acceptable, words in (
        ({"social_distance": [1.6, 1.1]}, "give [lowest, highest]"),
        ({"social_distance": [1.1, 9.0]}, "outside"),
        ({"volume": [1, 2]}, "volume"),
    ):
        out = client.post(
            s.url("/survey"), headers=alice, json={"preferred": preferred, "acceptable": acceptable}
        )
        assert out.status_code in (400, 422) and words in out.text, out.text
    s.control(
        "survey",
        expect=201,
        preferred=preferred,
        acceptable={"social_distance": [1.0, 1.75]},
        ratings={"calm": 5},
    )
    assert s.read()["survey"]["preferred"] == preferred
    assert s.read()["survey"]["acceptable"] == {"social_distance": [1.0, 1.75]}

    timeline = s.timeline()
    assert [p["name"] for p in timeline["parameters"]] == NAMES
    elapsed = timeline["elapsed"]
    assert elapsed == 300
    for p in timeline["parameters"]:
        seconds = timeline["seconds_at_level"][p["name"]]
        assert list(seconds) == [b["key"] for b in p["bins"]]  # every bin, in order
        assert abs(sum(seconds.values()) - elapsed) < 1e-6
    # The override's 35 s at 1.9 m are in the 1.90-2.05 m bin.
    assert timeline["seconds_at_level"]["social_distance"]["1.90"] >= 35 - 1e-6
    overridden = [seg for seg in timeline["segments"] if seg["reason"] == "override"]
    assert overridden and overridden[0]["labels"]["social_distance"] == "1.90 m"
    # Windows are the 10 s behaviours: 30 of them in 300 s.
    assert len(timeline["windows"]) == 30

    # Reports draw and export it.
    for fmt in ("pdf", "html", "json", "fhir"):
        report = client.get(s.url("/report"), headers=alice, params={"format": fmt})
        assert report.status_code == 200, (fmt, report.text[:300])
    html = client.get(s.url("/report"), headers=alice, params={"format": "html"}).text
    assert "1.90 m" in html or "1.90" in html
    export = client.get(s.url("/report"), headers=alice, params={"format": "csv"})
    assert export.status_code == 200
    files = zipfile.ZipFile(io.BytesIO(export.content))
    names = files.namelist()
    windows = next(n for n in names if n.endswith("windows.csv"))
    rows = list(csv.DictReader(io.StringIO(files.read(windows).decode())))
    assert len(rows) == 30
    assert {float(r["social_distance_level"]) for r in rows} >= {1.9}
    assert any(r["social_distance_label"] == "1.90 m" for r in rows)

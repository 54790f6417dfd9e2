"""GET /api/sessions/{id}/report in every format, checked against the session itself."""

from __future__ import annotations

import csv
import io
import json
import re
from datetime import datetime

import pytest
from fhir.resources.R4B.bundle import Bundle
from pypdf import PdfReader
from report_helpers import COUNTS, NOTE, Played, as_json, at, unzip

from app.reports.formats import FORMATS
from app.reports.models import ExportRecord
from app.sessions.entry_types import replay
from app.sessions.machine import Entry

WINDOW_ROW = re.compile(
    r"^(\d+) (\d+:\d\d)\u2013(\d+:\d\d) (.+?) (trial|held|clinician) (\d+) ([\d.]+) ([\d.]+) "
    r"(yes|no)$"
)


def pdf_text(body: bytes) -> str:
    reader = PdfReader(io.BytesIO(body))
    return "\n".join(page.extract_text() for page in reader.pages)


def fact(text: str, label: str) -> str:
    """The value beside ``label`` in the appendix's facts in numbers."""
    glance = text[text.index("In numbers") :]
    match = re.search(rf"^{re.escape(label)} (.+)$", glance, re.MULTILINE)
    assert match, f"{label!r} not in the report"
    return match.group(1)


def rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def settled_words(document: dict) -> str:
    return " \u00b7 ".join(d["label"] for d in document["summary"]["settled_behaviour"])


# --- the JSON export: the whole session ---------------------------------------------------


def test_the_json_export_is_the_whole_session_and_replays_to_its_state(played: Played):
    response = played.report("json")
    assert response.headers["content-type"] == "application/json"
    disposition = response.headers["content-disposition"]
    assert disposition == (
        f'attachment; filename="attune-P-0001-session-{played.id}-2025-03-03.json"'
    )
    document = as_json(response)
    assert document["schema_version"] == 1
    assert document["kind"] == "attune-session-export"
    session = played.read()
    assert document["session"]["settings"] == session["settings"]
    assert document["session"]["status"] == "finished"
    assert document["session"]["exercise_total"] == session["exercise_total"] == sum(COUNTS)
    assert document["patient"] == {"code": "P-0001", "birth_year": 1951}
    intake = document["intake"]
    assert (intake["instrument"], intake["version"], intake["personality"]) == (
        "epi",
        "1",
        "introvert",
    )
    assert intake["scores"] == {"E": 5, "N": 8, "L": 6}
    assert [f["code"] for f in intake["flags"]] == ["lie_scale_high"]
    # Every entry of the log, with its seq, type, time and data.
    logged = played.events()
    assert [(e["seq"], e["type"], e["data"]) for e in document["events"]] == [
        (e["seq"], e["type"], e["data"]) for e in logged
    ]
    assert [datetime.fromisoformat(e["at"]) for e in document["events"]] == [
        datetime.fromisoformat(e["at"].replace("Z", "+00:00")) for e in logged
    ]
    assert document["learner_summary"] == session["learner_summary"]
    assert document["survey"]["preferred"] == {"style": 2, "distance": 2, "speed": 1}
    # The stored state is what replaying the log gives.
    log = [Entry(e["type"], datetime.fromisoformat(e["at"]), e["data"]) for e in logged]
    machine, _ = replay(log)
    assert json.loads(json.dumps(machine.to_json())) == document["state"]
    summary = document["summary"]
    assert summary["windows"] == len(session["windows"]) == 10
    assert [w["exercises"] for w in summary["windows_table"]] == COUNTS
    assert summary["active_seconds"] == 300
    assert summary["paused_seconds"] == 60
    assert summary["notes"] == 1 and summary["clinician_overrides"] == 1
    assert summary["settled_behaviour"] == session["behaviour"]


# --- PDF and HTML: the same numbers as the JSON -------------------------------------------


def test_the_pdf_says_what_the_json_says(played: Played):
    document = as_json(played.report("json"))
    summary = document["summary"]
    response = played.report("pdf")
    assert response.headers["content-type"] == "application/pdf"
    assert response.headers["content-disposition"] == (
        f'inline; filename="attune-P-0001-session-{played.id}-2025-03-03.pdf"'
    )
    assert response.content.startswith(b"%PDF")
    text = pdf_text(response.content)

    assert fact(text, "Patient") == "P-0001"
    assert fact(text, "Exercises in total") == str(summary["exercise_total"])
    assert fact(text, "Exercises per minute") == f"{summary['exercises_per_minute']:.1f}"
    assert fact(text, "Adaptation windows").split()[0] == str(summary["windows"])
    assert fact(text, "Robot settled on") == settled_words(document)
    assert fact(text, "Session time") == "5:00 (plus 1:00 paused)"
    assert fact(text, "Patient said they preferred") == "Educative \u00b7 1.7 m \u00b7 0.1 m/s"
    # One row per window, each with the JSON's exercises and kind.
    windows = [m.groups() for line in text.splitlines() if (m := WINDOW_ROW.match(line.strip()))]
    assert len(windows) == summary["windows"]
    table = summary["windows_table"]
    assert [int(w[5]) for w in windows] == [w["exercises"] for w in table]
    assert [w[4] for w in windows] == ["trial"] * 4 + ["clinician"] * 4 + ["trial"] * 2
    assert [w[8] == "yes" for w in windows] == [w["told"] for w in table]
    # The intake, the protocol, the survey beside what the robot learned, overrides and notes.
    assert "Eysenck Personality Inventory" in text and "E 5, N 8, L 6" in text
    assert "Lie score 6 is 5 or more" in text
    assert "Therapy style, interaction distance and speed (Tapus 2008, Experiment 1)" in text
    assert "thompson: Gamma-Poisson model of counts" in text
    assert "Override: Educative" in text and f"Note: {NOTE}" in text
    # Settled, said, most time, whether the two agree (the patient said Educative, level 2).
    style = summary["settled_behaviour"][0]
    agrees = "yes" if style["level"] == 2 else "no"
    row = rf"^Therapy style {style['label']} Educative \w+ \(\d+%\) {agrees}$"
    assert re.search(row, text, re.M)
    assert "How the robot's behaviour changed" in text and "Time at each level" in text
    # Both charts are in it, as images.
    images = [
        image for page in PdfReader(io.BytesIO(response.content)).pages for image in page.images
    ]
    assert len(images) == 2


def test_the_html_is_one_self_contained_page_with_the_same_numbers(played: Played):
    document = as_json(played.report("json"))
    response = played.report("html")
    assert response.headers["content-type"] == "text/html; charset=utf-8"
    assert response.headers["content-disposition"].startswith('inline; filename="attune-P-0001')
    assert response.headers["content-security-policy"].startswith("default-src 'none'")
    page = response.text
    assert page.count('src="data:image/png;base64,') == 2
    # Nothing is loaded from elsewhere: no links, scripts, stylesheets or remote images.
    assert not re.search(r"(src|href)\s*=\s*[\"'](?!data:)", page)
    assert "<script" not in page and "@import" not in page and "url(" not in page
    text = re.sub(r"<[^>]+>", " ", page)
    text = re.sub(r"\s+", " ", text)
    summary = document["summary"]
    assert f"Exercises in total {summary['exercise_total']} " in text
    assert f"Adaptation windows {summary['windows']} (" in text
    assert f"Robot settled on {settled_words(document)} " in text
    assert NOTE in text  # for the patient's file: the note is kept


def test_text_is_escaped_in_the_html(make_patient, new_session):
    s = new_session(make_patient())
    s.post("start", at=at(0))
    s.post("notes", expect=201, text="<script>alert(1)</script> & more")
    page = s.report("html").text
    assert "<script>" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; more" in page


# --- CSV: tidy tables whose sums are the session's counts ---------------------------------


def test_the_csv_zip_holds_tidy_tables_whose_sums_are_the_sessions_counts(played: Played):
    response = played.report("csv")
    assert response.headers["content-type"] == "application/zip"
    assert response.headers["content-disposition"].endswith(
        f'filename="attune-P-0001-session-{played.id}-2025-03-03.csv.zip"'
    )
    files = unzip(response.content)
    assert set(files) == {"sessions.csv", "windows.csv", "events.csv", "data_dictionary.csv"}
    session = played.read()
    windows = rows(files["windows.csv"])
    assert [int(w["window"]) for w in windows] == list(range(10))
    assert sum(int(w["exercises"]) for w in windows) == session["exercise_total"] == sum(COUNTS)
    for w, read in zip(windows, session["windows"], strict=True):
        assert (float(w["start_s"]), float(w["end_s"])) == (read["start"], read["end"])
        assert float(w["rate_per_min"]) == read["rate"]
        assert float(w["rate_per_min"]) == pytest.approx(
            int(w["exercises"]) / (float(w["duration_s"]) / 60)
        )
        assert float(w["reward"]) == read["reward"]
        assert (w["trial"], w["told"]) == (str(read["trial"]).lower(), str(read["told"]).lower())
        levels = {name: int(w[f"{name}_level"]) for name in ("style", "distance", "speed")}
        assert levels == read["behaviour"]
        assert w["voice_level"] == ""  # a tapus-exp2 parameter: empty for this session
        assert w["patient_code"] == "P-0001" and int(w["session_id"]) == played.id
    # Window 3 held a pause: its clock times are 60 s further apart than its session times.
    opened, closed = (datetime.fromisoformat(windows[3][k]) for k in ("started_at", "ended_at"))
    assert (closed - opened).total_seconds() == 90
    # Physical values are the levels' (Tapus Table III, introvert): 1.2/1.7/2.2 m, 0.1-0.2 m/s.
    for w in windows:
        assert float(w["distance_m"]) == (1.2, 1.7, 2.2)[int(w["distance_level"]) - 1]
        assert float(w["speed_m_per_s"]) == (0.1, 0.15, 0.2)[int(w["speed_level"]) - 1]

    events = rows(files["events.csv"])
    assert [int(e["seq"]) for e in events] == [e["seq"] for e in played.events()]
    counted = [e for e in events if e["type"] == "exercise_counted"]
    assert sum(int(e["count"]) for e in counted) == session["exercise_total"]
    assert int(counted[-1]["exercise_total"]) == session["exercise_total"]
    assert all(e["weight_grams"] for e in counted)
    override = next(e for e in events if e["type"] == "clinician_override")
    assert override["style_level"] == "2" and override["distance_level"] == ""
    assert float(override["active_s"]) == 120  # no active_seconds in its data: computed
    # Every column of every table is explained, and nothing else is.
    dictionary = rows(files["data_dictionary.csv"])
    for name in ("sessions.csv", "windows.csv", "events.csv"):
        header = next(csv.reader(io.StringIO(files[name])))
        explained = [d["column"] for d in dictionary if d["file"] == name]
        assert explained == header, name
        assert all(d["description"] for d in dictionary if d["file"] == name)
    units = {(d["file"], d["column"]): d["unit"] for d in dictionary}
    assert units["windows.csv", "rate_per_min"] == "exercises/min"
    assert units["windows.csv", "start_s"] == "s"
    assert units["windows.csv", "distance_m"] == "m"
    (row,) = rows(files["sessions.csv"])
    assert int(row["exercise_total"]) == sum(COUNTS)
    assert int(row["windows"]) == 10 and row["exercises_in_open_window"] == "0"
    settled = as_json(played.report("json"))["summary"]["settled_behaviour"][0]["level"]
    assert (row["stated_style_level"], row["settled_style_level"]) == ("2", str(settled))
    # Shareable tables carry no free text a clinician typed.
    for text in files.values():
        assert NOTE not in text


# --- FHIR: a valid Bundle whose references all resolve ------------------------------------


def references(node) -> list[str]:
    if isinstance(node, dict):
        found = [node["reference"]] if isinstance(node.get("reference"), str) else []
        return found + [r for value in node.values() for r in references(value)]
    if isinstance(node, list):
        return [r for value in node for r in references(value)]
    return []


def check_bundle(bundle: dict) -> dict[str, list[dict]]:
    """The rules the models do not check; returns the resources by type."""
    Bundle.model_validate(bundle)
    assert bundle["type"] == "collection"
    urls = [entry["fullUrl"] for entry in bundle["entry"]]
    assert len(urls) == len(set(urls)), "fullUrls repeat"
    for entry in bundle["entry"]:
        assert entry["resource"].get("id"), entry
        assert entry["fullUrl"] == f"urn:uuid:{entry['resource']['id']}"
    unresolved = [r for r in references(bundle) if r not in urls]
    assert unresolved == []
    by_type: dict[str, list[dict]] = {}
    for entry in bundle["entry"]:
        by_type.setdefault(entry["resource"]["resourceType"], []).append(entry["resource"])
    return by_type


def test_the_fhir_bundle_is_valid_and_holds_the_session(played: Played):
    document = as_json(played.report("json"))
    response = played.report("fhir")
    assert response.headers["content-type"] == "application/fhir+json"
    bundle = as_json(response)
    resources = check_bundle(bundle)
    (patient,) = resources["Patient"]
    assert patient["identifier"][0]["value"] == "P-0001"
    assert patient["birthDate"] == "1951"
    assert "name" not in patient
    (answers,) = resources["QuestionnaireResponse"]
    assert answers["status"] == "completed"
    scores = {i["linkId"]: i["answer"][0] for i in answers["item"]}
    assert scores["score-E"] == {"valueInteger": 5}
    assert scores["personality"]["valueCoding"]["code"] == "introvert"
    (procedure,) = resources["Procedure"]
    assert procedure["status"] == "completed"
    events = document["events"]
    started = next(e["at"] for e in events if e["type"] == "started")
    finished = next(e["at"] for e in events if e["type"] == "finished")
    assert procedure["performedPeriod"] == {"start": started, "end": finished}
    observations = resources["Observation"]
    by_code = {}
    for o in observations:
        by_code.setdefault(o["code"]["coding"][0]["code"], []).append(o)
    (total,) = by_code["exercises-in-session"]
    assert total["valueQuantity"]["value"] == sum(COUNTS)
    assert len(total["hasMember"]) == len(by_code["exercises-in-window"]) == 10
    assert [o["valueQuantity"]["value"] for o in by_code["exercises-in-window"]] == COUNTS
    settled = {d["name"]: d for d in document["summary"]["settled_behaviour"]}
    (distance,) = by_code["robot-distance"]
    assert distance["valueQuantity"] == {
        "value": settled["distance"]["value"],
        "unit": "m",
        "system": "http://unitsofmeasure.org",
        "code": "m",
    }
    (speed,) = by_code["robot-speed"]
    assert speed["valueQuantity"]["code"] == "m/s"
    assert speed["valueQuantity"]["value"] == settled["speed"]["value"]
    (style,) = by_code["robot-style"]
    assert style["valueCodeableConcept"]["text"] == settled["style"]["label"]
    assert all(o["subject"] == {"reference": resources_url(bundle, patient)} for o in observations)
    assert NOTE not in response.text


def resources_url(bundle: dict, resource: dict) -> str:
    return next(e["fullUrl"] for e in bundle["entry"] if e["resource"] is resource)


# --- sessions with nothing to show still export -------------------------------------------


def exports_cleanly(s: Played) -> tuple[dict, str, dict, dict[str, str]]:
    """Every format answers; returns the JSON, the PDF's text, the FHIR bundle, the CSVs."""
    document = as_json(s.report("json"))
    pdf = pdf_text(s.report("pdf").content)
    assert fact(pdf, "Exercises in total") == str(document["summary"]["exercise_total"])
    html = s.report("html").text
    assert "Session report" in html
    files = unzip(s.report("csv").content)
    windows = rows(files["windows.csv"])
    events = rows(files["events.csv"])
    assert len(windows) == document["summary"]["windows"]
    summary = document["summary"]
    assert (
        sum(int(w["exercises"]) for w in windows) + summary["exercises_in_open_window"]
        == summary["exercise_total"]
        == sum(int(e["count"]) for e in events if e["type"] == "exercise_counted")
    )
    bundle = as_json(s.report("fhir"))
    check_bundle(bundle)
    return document, pdf, bundle, files


def test_a_session_with_no_exercises_exports_in_every_format(make_patient, new_session):
    s = new_session(make_patient(), session_minutes=1)
    s.post("start", at=at(0))
    s.post("clock", now=at(60))
    document, *_ = exports_cleanly(s)
    assert document["summary"]["exercise_total"] == 0
    assert document["summary"]["exercises_per_minute"] == 0
    assert [w["exercises"] for w in document["summary"]["windows_table"]] == [0, 0]


def test_an_aborted_session_exports_in_every_format(make_patient, new_session):
    s = new_session(make_patient())
    s.post("start", at=at(0))
    s.window(0, 30, 4)
    s.exercises(30, 45, 3)  # in a window the abort never closes
    s.post("abort", at=at(50), reason="fire alarm")
    document, pdf, bundle, files = exports_cleanly(s)
    summary = document["summary"]
    assert (summary["exercise_total"], summary["windows"]) == (7, 1)
    assert summary["exercises_in_open_window"] == 3
    assert summary["ended_by"] == "aborted"
    (procedure,) = [
        e["resource"] for e in bundle["entry"] if e["resource"]["resourceType"] == "Procedure"
    ]
    assert procedure["status"] == "not-done"
    assert "fire alarm" not in json.dumps(bundle)  # a clinician's own words stay out
    assert "fire alarm" not in "".join(files.values())
    assert "aborted at 0:50" in pdf
    # It had moved on to a trial in the window the abort left open; the report says so.
    assert re.search(r"\(the last closed window's; it was running .+ when\s+aborted\)", pdf, re.S)
    assert "Reason given fire alarm" in pdf  # the patient's file keeps it


def test_a_session_aborted_before_it_started_exports_in_every_format(make_patient, new_session):
    s = new_session(make_patient())
    s.post("abort")
    document, pdf, bundle, _ = exports_cleanly(s)
    assert document["summary"]["settled_behaviour"] is None
    assert "aborted before it started" in pdf
    kinds = [e["resource"]["resourceType"] for e in bundle["entry"]]
    assert kinds == ["Patient", "QuestionnaireResponse", "Procedure", "Observation"]


def test_a_stopped_pgrl_session_is_a_stopped_procedure(make_patient, new_session):
    s = new_session(make_patient(personality="extrovert"), learner="pgrl")
    s.post("start", at=at(0))
    for index in range(3):
        s.window(index * 30, index * 30 + 30, 4 + index)
    s.post("stop", at=at(100))
    document, text, bundle, _ = exports_cleanly(s)
    assert document["summary"]["ended_by"] == "stopped"
    assert document["summary"]["learner_preference"] is None
    procedure = next(
        e["resource"] for e in bundle["entry"] if e["resource"]["resourceType"] == "Procedure"
    )
    assert procedure["status"] == "stopped"
    assert fact(text, "Status") == "stopped by the clinician at 1:40"
    assert "Learner thinks best" not in text


# --- who may export, and the record of it -------------------------------------------------


def test_only_the_sessions_clinician_or_an_admin_gets_its_report(played: Played, bob, admin):
    for format in FORMATS:
        other = played.report(format, expect=404, headers=bob)
        assert other.json()["detail"] == f"session {played.id} not found"
        assert played.report(format, headers=admin).content
    missing = played.client.get("/api/sessions/999/report", headers=played.headers)
    assert missing.status_code == 404
    bad = played.report("docx", expect=422).json()["detail"]
    assert "format" in bad
    assert all(f"'{f}'" in bad for f in FORMATS)
    played.client.cookies.clear()  # signing in set a cookie; without it, no one is signed in
    assert played.client.get(played.url("/report")).status_code == 401


def test_every_export_is_recorded(played: Played, app, bob, admin):
    played.report("pdf")
    played.report("fhir")
    played.report("csv", headers=admin)
    played.report("json", expect=404, headers=bob)  # refused: not an export
    with app.state.sessionmaker() as db:
        records = db.query(ExportRecord).order_by(ExportRecord.id).all()
        assert [(r.kind, r.format, r.via) for r in records] == [
            ("session report", "pdf", "api"),
            ("session report", "fhir", "api"),
            ("session report", "csv", "api"),
        ]
        assert {r.session_ids[0] for r in records} == {played.id}
        assert {r.patient_ids[0] for r in records} == {played.created["patient_id"]}
        alice_id = played.created["clinician_id"]
        assert [r.clinician_id for r in records][:2] == [alice_id, alice_id]
        assert records[2].clinician_id != alice_id
        assert records[0].details["filename"].endswith(".pdf")
    own = played.client.get("/api/exports", headers=played.headers).json()
    assert [r["format"] for r in own] == ["fhir", "pdf"]
    everyone = played.client.get("/api/exports", headers=admin).json()
    assert [r["format"] for r in everyone] == ["csv", "fhir", "pdf"]
    assert played.client.get("/api/exports", headers=bob).json() == []

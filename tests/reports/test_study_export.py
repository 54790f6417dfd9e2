"""Study export: every session of some patients as tidy CSVs, by API and command line."""

from __future__ import annotations

import contextlib
import csv
import getpass
import io
import zipfile

import pytest
from report_helpers import NOTE, as_json, at, play_full, unzip
from sqlalchemy import select

from app.cli import main
from app.db import utcnow
from app.reports import csv_export, service
from app.reports.models import ExportRecord
from app.sessions.models import TherapySession


def rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


@pytest.fixture
def study(client, alice, bob, make_patient, new_session):
    """Alice's patients A (two sessions) and B (one aborted), and Bob's patient C."""
    a = make_patient("A-1")
    b = make_patient("B-2", personality="extrovert", birth_year=None)
    c = make_patient("C-3", headers=bob)
    full = play_full(new_session(a))
    short = new_session(a, learner="pgrl")
    short.post("start", at=at(0))
    short.window(0, 30, 2)
    short.post("stop", at=at(40), reason="patient asked to stop")
    aborted = new_session(b)
    aborted.post("start", at=at(0))
    aborted.exercises(0, 20, 3)
    aborted.post("abort", at=at(25))
    theirs = new_session(c, headers=bob)
    theirs.post("start", at=at(0))
    return {"ids": (a, b, c), "sessions": (full, short, aborted, theirs)}


def check_tables(files: dict[str, str], sessions) -> None:
    """Every session's rows are there, and their sums are the session's counts."""
    assert set(files) == {"sessions.csv", "windows.csv", "events.csv", "data_dictionary.csv"}
    listed = rows(files["sessions.csv"])
    assert [int(r["session_id"]) for r in listed] == [s.id for s in sessions]
    windows, events = rows(files["windows.csv"]), rows(files["events.csv"])
    for s in sessions:
        document = as_json(s.report("json"))
        summary = document["summary"]
        own = [w for w in windows if int(w["session_id"]) == s.id]
        assert len(own) == summary["windows"]
        assert {w["patient_code"] for w in own} <= {document["patient"]["code"]}
        logged = [e for e in events if int(e["session_id"]) == s.id]
        assert [int(e["seq"]) for e in logged] == list(range(1, len(document["events"]) + 1))
        counted = sum(int(e["count"]) for e in logged if e["type"] == "exercise_counted")
        in_windows = sum(int(w["exercises"]) for w in own)
        assert counted == summary["exercise_total"]
        assert in_windows + summary["exercises_in_open_window"] == summary["exercise_total"]
    dictionary = rows(files["data_dictionary.csv"])
    for name in ("sessions.csv", "windows.csv", "events.csv"):
        header = next(csv.reader(io.StringIO(files[name])))
        assert [d["column"] for d in dictionary if d["file"] == name] == header
    # No free text a clinician typed: not the note, not a reason in their own words.
    everything = "".join(files.values())
    assert NOTE not in everything
    assert "patient asked to stop" not in everything
    assert "(free text withheld)" in everything


def test_a_clinician_exports_their_chosen_patients_sessions(study, client, alice, app):
    a, b, _ = study["ids"]
    full, short, aborted, _ = study["sessions"]
    response = client.get("/api/studies/export", params={"patient_ids": f"{a},{b}"}, headers=alice)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/zip"
    assert response.headers["content-disposition"].startswith('attachment; filename="attune-study-')
    files = unzip(response.content)
    check_tables(files, [full, short, aborted])
    listed = rows(files["sessions.csv"])
    assert [r["patient_code"] for r in listed] == ["A-1", "A-1", "B-2"]
    assert [r["ended_by"] for r in listed] == ["finished", "stopped", "aborted"]
    assert [r["birth_year"] for r in listed] == ["1951", "1951", ""]
    # Only one patient: only their sessions.
    one = client.get("/api/studies/export", params={"patient_ids": str(b)}, headers=alice)
    assert [int(r["session_id"]) for r in rows(unzip(one.content)["sessions.csv"])] == [aborted.id]
    # Without patient_ids: every patient the clinician sees, never another's.
    every = client.get("/api/studies/export", headers=alice)
    assert {r["patient_code"] for r in rows(unzip(every.content)["sessions.csv"])} == {
        "A-1",
        "B-2",
    }
    with app.state.sessionmaker() as db:
        records = db.scalars(select(ExportRecord).where(ExportRecord.kind == "study export")).all()
        assert [r.patient_ids for r in records] == [[a, b], [b], [a, b]]
        assert records[0].session_ids == [full.id, short.id, aborted.id]
        assert {(r.format, r.via) for r in records} == {("csv", "api")}


def test_another_clinicians_patient_is_not_found_and_an_admin_may_export_anyone(
    study, client, alice, admin
):
    a, _, c = study["ids"]
    refused = client.get("/api/studies/export", params={"patient_ids": f"{a},{c}"}, headers=alice)
    assert refused.status_code == 404
    assert refused.json()["detail"] == f"patient {c} not found"
    everyone = client.get("/api/studies/export", headers=admin)
    assert everyone.status_code == 200
    check_tables(unzip(everyone.content), study["sessions"])
    for bad in ("1,x", "0", "-3"):
        response = client.get("/api/studies/export", params={"patient_ids": bad}, headers=alice)
        assert response.status_code == 422, bad
        assert "patient" in response.json()["detail"]


def test_attune_export_study_writes_the_zip_and_records_it(
    study, settings, app, monkeypatch, tmp_path, capsys
):
    a, b, c = study["ids"]
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.database_url)
    out = tmp_path / "exports" / "study-1"
    assert main(["export", "study", "--out", str(out), "--patient-ids", f"{a},{b}"]) == 0
    printed, err = capsys.readouterr()
    assert err == ""
    (written,) = out.iterdir()
    assert printed.strip() == f"wrote {written}: 3 sessions of 2 patients"
    with zipfile.ZipFile(written) as archive:
        files = {name: archive.read(name).decode() for name in archive.namelist()}
    check_tables(files, study["sessions"][:3])
    # Space-separated ids, and every patient when none are given.
    two = ["--patient-ids", str(a), str(c)]
    assert main(["export", "study", "--out", str(tmp_path / "two"), *two]) == 0
    assert main(["export", "study", "--out", str(tmp_path / "all")]) == 0
    capsys.readouterr()
    (everyone,) = (tmp_path / "all").iterdir()
    with zipfile.ZipFile(everyone) as archive:
        listed = rows(archive.read("sessions.csv").decode())
    assert len(listed) == 4
    with app.state.sessionmaker() as db:
        studies = select(ExportRecord).where(ExportRecord.kind == "study export")
        records = db.scalars(studies.order_by(ExportRecord.id)).all()
        assert [(r.via, r.clinician_id) for r in records] == [("cli", None)] * 3
        assert [r.patient_ids for r in records] == [[a, b], [a, c], [a, b, c]]
        assert records[0].system_user == getpass.getuser()
        assert records[0].details["filename"] == written.name
    # An unknown patient: a clear message, no file and no record.
    assert main(["export", "study", "--out", str(tmp_path / "none"), "--patient-ids", "999"]) == 2
    assert capsys.readouterr().err.strip() == "attune: error: patient 999 not found"
    assert not (tmp_path / "none").exists() or not any((tmp_path / "none").iterdir())
    code = main(["export", "study", "--out", str(tmp_path / "x"), "--patient-ids", "1,two"])
    assert code == 2
    assert "--patient-ids" in capsys.readouterr().err
    # A folder that cannot be written is refused before the export is made, not after.
    (tmp_path / "file").write_text("")
    with pytest.raises(SystemExit) as refused:
        main(["export", "study", "--out", str(tmp_path / "file" / "study")])
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --out: cannot write to {tmp_path / 'file' / 'study'}: " in err
    with app.state.sessionmaker() as db:
        assert len(db.scalars(studies).all()) == 3


def test_attune_export_study_with_no_sessions_says_so_and_writes_nothing(
    make_patient, settings, app, monkeypatch, tmp_path, capsys
):
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.database_url)
    out = tmp_path / "exports"
    assert main(["export", "study", "--out", str(out)]) == 1
    printed, err = capsys.readouterr()
    assert printed == ""
    assert err.strip() == "attune: nothing to export: the database holds no sessions"
    patient = make_patient("A-1")
    assert main(["export", "study", "--out", str(out), "--patient-ids", str(patient)]) == 1
    assert capsys.readouterr().err.strip() == (
        f"attune: nothing to export: patient(s) {patient} have no sessions"
    )
    assert not out.exists()
    with app.state.sessionmaker() as db:
        assert db.scalars(select(ExportRecord)).all() == []


def test_the_study_zip_streams_a_session_at_a_time_with_the_tables_of_all(study, app):
    a, b, c = study["ids"]
    with app.state.sessionmaker() as db:
        export = service.study_export(db, clinician=None, patient_ids=[a, b, c], now=utcnow())
        contents = [
            service.session_content(db, session=db.get(TherapySession, i), now=export.exported_at)
            for i in export.session_ids
        ]
        whole = csv_export.tables(contents)  # the tables built in memory, all sessions at once
    assert len(export.session_ids) == 4
    with app.state.sessionmaker() as db:
        pieces = export.chunks(lambda: contextlib.nullcontext(db))
        first = next(pieces)
        # Written after the first session was read, before the next: one in memory at a time.
        held = [o for o in db.identity_map.values() if isinstance(o, TherapySession)]
        assert [s.id for s in held] == [export.session_ids[0]]
        rest = list(pieces)
    assert unzip(first + b"".join(rest)) == whole

"""`attune session import`: a session exported on one server, recreated on another."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from report_helpers import add_patient, add_session, as_json, at, clinic, play_full
from sqlalchemy import func, select

from app.cli import main
from app.models import Base
from app.reports.models import ExportRecord


@pytest.fixture
def target(settings, monkeypatch, tmp_path):
    """`attune` commands run against the test's own database (the one `client` serves)."""
    monkeypatch.chdir(tmp_path)  # no stray .env
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.database_url)
    return settings


@pytest.fixture(scope="module")
def played_elsewhere(sqlite_template, tmp_path_factory) -> tuple[dict, dict]:
    """A finished session played at another clinic: its JSON export, and the session as
    created there (with its device tokens). Made once: the tests only read it."""
    with clinic(sqlite_template, tmp_path_factory.mktemp("elsewhere")) as other:
        patient = add_patient(other.client, other.headers)
        s = play_full(add_session(other.client, other.headers, patient))
        return as_json(s.report("json")), s.created


@pytest.fixture
def exported(played_elsewhere, tmp_path) -> tuple[dict, Path, dict]:
    """The session played elsewhere, its export written to a file."""
    document, created = played_elsewhere
    path = tmp_path / "session.json"
    path.write_text(json.dumps(document))
    return json.loads(json.dumps(document)), path, created


def counts(app) -> dict[str, int]:
    with app.state.sessionmaker() as db:
        return {
            t.name: db.scalar(select(func.count()).select_from(t))
            for t in Base.metadata.sorted_tables
        }


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def without_ids(events: list[dict]) -> list[tuple]:
    """The log's contents; the first entry's database ids are this server's."""
    result = []
    for e in events:
        data = e["data"]
        if e["type"] == "created":
            data = {k: v for k, v in data.items() if k not in ("patient_id", "intake_id")}
        result.append((e["seq"], e["type"], e["at"], data))
    return result


def test_an_exported_session_is_recreated_on_another_server_and_replays_the_same(
    exported, target, client, alice, app, capsys
):
    document, path, created_there = exported
    code, out, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert (code, err) == (0, "")
    source_id = document["session"]["id"]
    sessions = client.get("/api/sessions", headers=alice).json()["items"]
    assert len(sessions) == 1
    imported = sessions[0]
    assert out.strip() == (
        f"imported session {source_id} as session {imported['id']} (finished, "
        f"{len(document['events'])} log entries, replay consistent) for new patient P-0001, "
        "clinician alice"
    )
    assert "token" not in out  # the new device tokens are never shown
    url = f"/api/sessions/{imported['id']}"
    verdict = client.get(f"{url}/verify", headers=alice).json()
    assert verdict == {"entries": len(document["events"]), "consistent": True, "mismatches": []}
    again = as_json(client.get(f"{url}/report", params={"format": "json"}, headers=alice))
    assert without_ids(again["events"]) == without_ids(document["events"])
    created = again["events"][0]["data"]
    assert created["patient_id"] == imported["patient_id"]
    intakes = client.get(f"/api/patients/{imported['patient_id']}/intakes", headers=alice).json()
    assert [i["id"] for i in intakes] == [created["intake_id"]]
    assert again["state"] == document["state"]
    assert again["summary"] == document["summary"]
    assert again["learner_summary"] == document["learner_summary"]
    assert again["survey"] == document["survey"]
    assert again["intake"] == document["intake"]
    assert again["patient"] == document["patient"]
    for key in ("settings", "status", "seed", "created_at", "exercise_total", "last_seq"):
        assert again["session"][key] == document["session"][key], key
    (patient,) = client.get("/api/patients", headers=alice).json()
    assert (patient["id"], patient["code"], patient["birth_year"]) == (
        imported["patient_id"],
        "P-0001",
        1951,
    )
    # The other server's device tokens mean nothing here.
    for device in ("robot", "scale"):
        assert created_there[f"{device}_token"] not in out
    robot = {"Authorization": f"Bearer {created_there['robot_token']}"}
    refused = client.get(f"{url}/robot-command", headers=robot)
    assert refused.status_code == 403
    assert "not session" in refused.json()["detail"]
    with app.state.sessionmaker() as db:
        (record,) = db.scalars(
            select(ExportRecord).where(ExportRecord.kind == "session import")
        ).all()
        assert (record.kind, record.format, record.via) == ("session import", "json", "cli")
        assert record.session_ids == [imported["id"]]
        assert record.details["source_session_id"] == source_id
    # The audit log has it too, by the command line, naming the new session.
    code, out, _ = run(capsys, "audit", "list", "--actor", "cli")
    assert code == 0 and f"cli  session.import  session:{imported['id']}  ok" in out
    # The same session twice is refused, and nothing is added.
    before = counts(app)
    code, out, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert code == 2
    assert f"already here as session {imported['id']}" in err
    assert counts(app) == before


def test_an_import_attaches_to_the_patient_with_that_code(
    exported, target, client, alice, bob, app, capsys
):
    _, path, _ = exported
    mine = add_patient(client, alice, code="p-0001", birth_year=None)  # the code, in any case
    code, out, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert code == 0, err
    assert "for existing patient p-0001" in out
    (session,) = client.get("/api/sessions", headers=alice).json()["items"]
    assert session["patient_id"] == mine
    intakes = client.get(f"/api/patients/{mine}/intakes", headers=alice).json()
    assert len(intakes) == 2  # the patient's own, and the session's from the other clinic
    # Another clinician's patient with that code is theirs: refused, nothing stored.
    before = counts(app)
    code, out, err = run(capsys, "session", "import", str(path), "--clinician", "bob")
    assert code == 2
    assert "another clinician's patient" in err
    assert counts(app) == before


def test_the_session_is_for_the_only_admin_unless_a_clinician_is_named(
    exported, target, client, make_user, admin, capsys
):
    _, path, _ = exported
    code, _, err = run(capsys, "session", "import", str(path), "--clinician", "nobody")
    assert (code, err.strip()) == (
        2,
        "attune: error: there is no clinician 'nobody' on this server",
    )
    make_user("root2", role="admin")
    code, _, err = run(capsys, "session", "import", str(path))
    assert code == 2
    assert "this server has 2 admins; name the clinician" in err
    assert "--clinician USERNAME" in err


def test_without_an_admin_the_clinician_must_be_named(exported, target, alice, capsys):
    _, path, _ = exported
    code, _, err = run(capsys, "session", "import", str(path))
    assert code == 2
    assert "this server has no admin" in err


def test_with_one_admin_the_session_is_theirs(exported, target, client, admin, capsys):
    _, path, _ = exported
    assert run(capsys, "session", "import", str(path))[0] == 0
    (session,) = client.get("/api/sessions", headers=admin).json()["items"]
    assert session["clinician_id"] == client.get("/api/auth/me", headers=admin).json()["id"]


def tamper(document: dict, how: str) -> dict | str | list:
    d = json.loads(json.dumps(document))
    if how == "not an object":
        return [d]
    if how == "not an export":
        return {"resourceType": "Bundle", "type": "collection", "entry": []}
    if how == "schema 2":
        d["schema_version"] = 2
        return d
    if how == "no events":
        d["events"] = []
        return d
    if how == "a count changed":
        event = next(e for e in d["events"] if e["type"] == "exercise_counted")
        event["data"]["count"] = 3
        return d
    if how == "an entry dropped":
        index = next(i for i, e in enumerate(d["events"]) if e["type"] == "window_closed")
        del d["events"][index]
        for seq, e in enumerate(d["events"], start=1):
            e["seq"] = seq
        d["session"]["last_seq"] = len(d["events"])
        return d
    if how == "the state changed":
        d["state"]["engine"]["learner"]["windows_told"] += 1
        return d
    if how == "a gap in the log":
        d["events"][5]["seq"] = 99
        return d
    if how == "the intake changed":
        d["intake"]["personality"] = "extrovert"
        return d
    raise AssertionError(how)


@pytest.mark.parametrize(
    ("how", "says"),
    [
        ("not an object", "this is not an Attune session export"),
        ("not an export", 'no "kind": "attune-session-export"'),
        ("schema 2", "schema_version 2; this Attune reads schema_version 1 only"),
        ("no events", "the export is damaged: events"),
        ("a count changed", "does not replay to the state it includes"),
        ("an entry dropped", "does not replay to the state it includes"),
        ("the state changed", "the state in the file differs from the replayed one"),
        ("a gap in the log", "not numbered 1, 2, 3"),
        ("the intake changed", "the export's intake scores as introvert"),
    ],
)
def test_a_file_that_is_not_a_good_export_is_refused_and_nothing_is_stored(
    exported, target, app, alice, capsys, tmp_path, how, says
):
    document, _, _ = exported
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(tamper(document, how)))
    before = counts(app)
    code, out, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert (code, out) == (2, "")
    assert err.startswith("attune: error: ")
    assert says in err
    assert counts(app) == before


def test_a_file_that_is_not_json_or_not_there_is_refused(target, alice, capsys, tmp_path):
    path = tmp_path / "report.pdf"
    path.write_bytes(b"%PDF-1.4 not json")
    code, _, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert code == 2 and "the file is not JSON" in err
    code, _, err = run(capsys, "session", "import", str(tmp_path / "missing.json"))
    assert code == 2 and "cannot read" in err and "missing.json" in err


def test_an_import_that_fails_late_stores_nothing(
    exported, target, app, alice, capsys, monkeypatch
):
    """All or nothing: a failure after the rows were added rolls every one of them back."""
    from app.reports import importer

    _, path, _ = exported
    monkeypatch.setattr(
        importer, "verify", lambda db, session: {"consistent": False, "mismatches": ["forced"]}
    )
    before = counts(app)
    code, _, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert code == 2 and "forced" in err
    assert counts(app) == before


def test_a_live_session_that_has_not_ended_is_not_imported(
    other_clinic, target, app, alice, capsys, tmp_path
):
    patient = add_patient(other_clinic.client, other_clinic.headers)
    s = add_session(other_clinic.client, other_clinic.headers, patient, clock="live")
    s.post("start")
    path = tmp_path / "live.json"
    path.write_bytes(s.report("json").content)
    before = counts(app)
    code, _, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert code == 2
    assert "the session is running: a live session can be imported once it has ended" in err
    assert counts(app) == before
    # Once ended, it imports.
    s.post("stop")
    path.write_bytes(s.report("json").content)
    assert run(capsys, "session", "import", str(path), "--clinician", "alice")[0] == 0


def test_an_aborted_session_with_no_exercises_round_trips(
    other_clinic, target, client, alice, capsys, tmp_path
):
    patient = add_patient(other_clinic.client, other_clinic.headers, birth_year=None)
    s = add_session(other_clinic.client, other_clinic.headers, patient)
    s.post("start", at=at(0))
    s.post("abort", at=at(10))
    document = as_json(s.report("json"))
    path = tmp_path / "aborted.json"
    path.write_text(json.dumps(document))
    assert run(capsys, "session", "import", str(path), "--clinician", "alice")[0] == 0
    (session,) = client.get("/api/sessions", headers=alice).json()["items"]
    assert session["status"] == "aborted"
    verdict = client.get(f"/api/sessions/{session['id']}/verify", headers=alice).json()
    assert verdict["consistent"] is True


def hostile(document: dict, how: str) -> dict:
    """An export changed as a hostile review changed it (issue 9): what the API would refuse."""
    d = json.loads(json.dumps(document))
    first = {e["type"]: e for e in reversed(d["events"])}
    if how == "a survey level that is markup":
        first["survey"]["data"]["preferred"]["style"] = "<script>"
    elif how == "a negative count":
        first["exercise_counted"]["data"]["count"] = -1
    elif how == "a huge count":
        first["exercise_counted"]["data"]["count"] = 10**15
    elif how == "a microsecond window":
        first["created"]["data"]["settings"]["window_seconds"] = 1e-6
    elif how == "a note with extra keys":
        first["note"]["data"]["extra"] = '=HYPERLINK("http://evil.example")'
    elif how == "a birth year before 1900":
        d["patient"]["birth_year"] = 1066
    else:
        raise AssertionError(how)
    return d


@pytest.mark.parametrize(
    "how",
    [
        "a survey level that is markup",
        "a negative count",
        "a huge count",
        "a microsecond window",
        "a note with extra keys",
        "a birth year before 1900",
    ],
)
def test_an_import_takes_only_what_the_api_would_take(
    exported, target, app, alice, capsys, tmp_path, how
):
    document, _, _ = exported
    path = tmp_path / "hostile.json"
    path.write_text(json.dumps(hostile(document, how)))
    before = counts(app)
    code, out, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert (code, out) == (2, "")
    assert "is not what the API accepts" in err, err
    assert len(err.strip().splitlines()) == 1
    assert counts(app) == before


@pytest.mark.parametrize(
    ("content", "says"),
    [
        ("[" * 100_000 + "]" * 100_000, "nests deeper than"),
        ('{"a": ' * 40 + "1" + "}" * 40, "nests deeper than"),
        ('{"kind": "attune-session-export", "x": NaN}', "NaN, which is not standard JSON"),
        ('{"kind": "attune-session-export", "x": -Infinity}', "-Infinity"),
    ],
)
def test_deep_or_non_standard_json_is_refused_with_one_line(
    target, app, alice, capsys, tmp_path, content, says
):
    path = tmp_path / "odd.json"
    path.write_text(content)
    before = counts(app)
    code, out, err = run(capsys, "session", "import", str(path), "--clinician", "alice")
    assert (code, out) == (2, "")
    assert says in err and "Traceback" not in err
    assert counts(app) == before

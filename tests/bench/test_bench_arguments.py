"""Bad arguments to `attune bench adaptation|ingest|list`: exit 2, saying what is wrong."""

from __future__ import annotations

import json
import sqlite3

import pytest

from app.cli import main

ADAPTATION = ["bench", "adaptation", "--patients", "2"]
PROXEMICS = [*ADAPTATION, "--protocol", "mitsunaga-proxemics"]
INGEST = ["bench", "ingest", "--sessions", "1", "--seconds", "1"]

REFUSED_BY_THE_PARSER = {
    "ingest sessions 0": ([*INGEST, "--sessions", "0"], "--sessions: 0 must be at least 1"),
    "ingest rate -1": ([*INGEST, "--rate", "-1"], "--rate: -1 must be a positive number"),
    "ingest seconds abc": ([*INGEST, "--seconds", "abc"], "--seconds: 'abc' is not a number"),
    "ingest workers 1.5": ([*INGEST, "--workers", "1.5"], "--workers: '1.5' is not a whole"),
    "ingest database-url not a url": (
        [*INGEST, "--database-url", "nope"],
        "--database-url: 'nope' is not a database URL",
    ),
    "ingest database-url mysql": (
        [*INGEST, "--database-url", "mysql://h/db"],
        "Attune runs on SQLite or PostgreSQL",
    ),
    "ingest database-url no such driver": (
        [*INGEST, "--database-url", "postgresql+nodriver://h/db"],
        "no driver 'postgresql+nodriver'",
    ),
    "ingest database-url in memory": (
        [*INGEST, "--database-url", "sqlite://"],
        "give SQLite a file",
    ),
    "ingest trace in no folder": (
        [*INGEST, "--trace", "/nonexistent-folder/trace.json"],
        "--trace: there is no folder /nonexistent-folder",
    ),
    "list sessions -5": (["bench", "list", "--sessions", "-5"], "--sessions: -5 must be at least"),
    "list repeat 0": (["bench", "list", "--repeat", "0"], "--repeat: 0 must be at least 1"),
    "adaptation patients 0": ([*ADAPTATION, "--patients", "0"], "--patients: 0 must be at least"),
    "adaptation sessions x": ([*ADAPTATION, "--sessions", "x"], "--sessions: 'x' is not a whole"),
    "adaptation cohort unknown": ([*ADAPTATION, "--cohort", "nope"], "invalid choice: 'nope'"),
}


@pytest.mark.parametrize("case", sorted(REFUSED_BY_THE_PARSER))
def test_the_parser_refuses_with_exit_2_naming_the_option(capsys, case):
    argv, expected = REFUSED_BY_THE_PARSER[case]
    with pytest.raises(SystemExit) as refused:
        main(argv)
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err


def test_a_sqlite_file_in_no_writable_folder_is_refused_before_a_server_starts(capsys, tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(SystemExit) as refused:
        main([*INGEST, "--database-url", f"sqlite:///{tmp_path / 'file' / 'bench.db'}"])
    assert refused.value.code == 2
    assert f"--database-url: {tmp_path / 'file'} is a file, not a folder" in capsys.readouterr().err


def write(tmp_path, text: str | bytes) -> str:
    path = tmp_path / "cohort.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(path)


def holding_a_table(tmp_path) -> str:
    path = tmp_path / "clinic.db"
    with sqlite3.connect(path) as connection:
        connection.execute("CREATE TABLE kept (id INTEGER)")
    return f"sqlite:///{path}"


REFUSED_BY_THE_COMMAND = {
    # A 1000 s window in a 15-minute session ran one cut-short window and printed its figures.
    "window longer than the session": (
        lambda tmp: [*ADAPTATION, "--window", "1000"],
        "a window is longer than the session: 1000 s windows in a 15-minute session",
    ),
    "drift with one session": (
        lambda tmp: [*ADAPTATION, "--drift-after", "1"],
        "--drift-after needs --sessions 2 or more",
    ),
    "drift after the last session": (
        lambda tmp: [*ADAPTATION, "--drift-after", "3", "--sessions", "3"],
        "--drift-after 3 must be below --sessions 3 (1 .. 2)",
    ),
    # The proxemics benchmark ran without them and printed one session's figures.
    "proxemics with exercise options": (
        lambda tmp: [*PROXEMICS, "--sessions", "3", "--gate", "off"],
        "--gate, --sessions: options of the exercise protocols",
    ),
    "proxemics cohort not text": (
        lambda tmp: [*PROXEMICS, "--cohort-file", write(tmp, b"\xff\xfe")],
        "cohort.json: not UTF-8 text",
    ),
    "proxemics participant not an object": (
        lambda tmp: [*PROXEMICS, "--cohort-file", write(tmp, '{"participants": [5]}')],
        "participant 1: a participant is a JSON object, not 5",
    ),
    "proxemics participant without its intervals": (
        lambda tmp: [*PROXEMICS, "--cohort-file", write(tmp, json.dumps({"participants": [{}]}))],
        "participant 1: missing field 'acceptable'",
    ),
    "cohort file not text": (
        lambda tmp: [*ADAPTATION, "--cohort-file", write(tmp, b"\xff\xfe")],
        "cohort.json': not UTF-8 text",
    ),
    "ingest on a database that is not there": (
        lambda tmp: [*INGEST, "--database-url", "postgresql+psycopg://u:secret@127.0.0.1:1/db"],
        "cannot open the database postgresql+psycopg://u:***@127.0.0.1:1/db: connection failed",
    ),
    "list on a database that is not there": (
        lambda tmp: [
            "bench",
            "list",
            "--database-url",
            "postgresql+psycopg://u:secret@127.0.0.1:1/db",
        ],
        "cannot open the database postgresql+psycopg://u:***@127.0.0.1:1/db: connection failed",
    ),
    "list on a database that holds tables": (
        lambda tmp: ["bench", "list", "--database-url", holding_a_table(tmp)],
        "is not empty (1 tables): bench list fills a database with sessions and drops them",
    ),
    "ingest with --server and --workers": (
        lambda tmp: [*INGEST, "--server", "http://127.0.0.1:1", "--workers", "2"],
        "--database-url and --workers are for the server it starts, not --server",
    ),
}


@pytest.mark.parametrize("case", sorted(REFUSED_BY_THE_COMMAND))
def test_the_command_refuses_with_exit_2_saying_what_is_wrong(capsys, tmp_path, case):
    make_argv, expected = REFUSED_BY_THE_COMMAND[case]
    assert main(make_argv(tmp_path)) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("attune: error: ") and expected in err, err
    assert "secret" not in err


def test_ingest_against_a_server_it_cannot_reach_or_as_no_one_exits_2(capsys, monkeypatch):
    monkeypatch.setenv("ATTUNE_PASSWORD", "pw")
    monkeypatch.delenv("ATTUNE_USERNAME", raising=False)
    assert main([*INGEST, "--server", "http://127.0.0.1:1"]) == 2
    assert "--server: give the account to sign in as with --username" in capsys.readouterr().err
    argv = [*INGEST, "--server", "http://127.0.0.1:1", "--username", "u"]
    assert main(argv) == 2
    assert "attune: error: cannot reach http://127.0.0.1:1: " in capsys.readouterr().err

"""attune db backup / restore: a round trip gives every session back, replaying exactly."""

from __future__ import annotations

import gzip
import os
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta

import pytest
from sqlalchemy import text

from app.cli import main
from app.db import make_engine, make_sessionmaker
from app.operations.backup import BackupError, _engine_rows, backup, restore
from app.sessions import service
from app.sessions.entry_types import replay
from app.sessions.models import TherapySession

T0 = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)


def at(seconds: float) -> str:
    return (T0 + timedelta(seconds=seconds)).isoformat()


def patient_with_session(client, headers, code: str, **session) -> dict:
    patient = client.post("/api/patients", json={"code": code}, headers=headers).json()
    client.post(
        f"/api/patients/{patient['id']}/intake",
        json={"instrument": "epi", "scores": {"E": 19, "N": 8, "L": 2}},
        headers=headers,
    ).raise_for_status()
    body = {"patient_id": patient["id"], "protocol": "tapus-exp1", "learner": "pgrl", **session}
    created = client.post("/api/sessions", json=body, headers=headers)
    created.raise_for_status()
    return created.json()


@pytest.fixture
def clinic(client, alice) -> dict[str, int]:
    """Two sessions with a log worth keeping: one played to its end, one live with a held event."""
    played = patient_with_session(client, alice, "P-1", clock="simulated", settings={"seed": 4})
    sid = played["id"]
    scale = {"Authorization": f"Bearer {played['scale_token']}"}
    client.post(f"/api/sessions/{sid}/start", json={"at": at(0)}, headers=alice).raise_for_status()
    events = [{"id": f"e-{i}", "occurred_at": at(2.5 * i), "count": 1} for i in range(1, 80)]
    client.post(
        f"/api/sessions/{sid}/exercise-events", json={"events": events}, headers=scale
    ).raise_for_status()
    client.post(f"/api/sessions/{sid}/notes", json={"text": "tired"}, headers=alice)
    client.post(f"/api/sessions/{sid}/stop", json={"at": at(210)}, headers=alice).raise_for_status()
    live = patient_with_session(client, alice, "P-2", clock="live")
    client.post(f"/api/sessions/{live['id']}/start", headers=alice).raise_for_status()
    held = {"id": "b-1", "occurred_at": at(0), "count": 2, "reason": "before the start"}
    client.post(
        f"/api/sessions/{live['id']}/held-events",
        json={"events": [held]},
        headers={"Authorization": f"Bearer {live['scale_token']}"},
    ).raise_for_status()
    return {"played": sid, "live": live["id"]}


@pytest.fixture
def empty_target(database_url, tmp_path, request) -> Iterator[str]:
    """A database to restore into, of the same kind as the test's, with nothing in it."""
    if database_url.startswith("sqlite"):
        yield f"sqlite:///{tmp_path / 'restored' / 'attune.db'}"
        return
    yield request.getfixturevalue("empty_postgres")


def snapshot(url: str) -> tuple[list, dict[int, dict]]:
    """Every row of every table, and every session's state as replaying its log gives it."""
    engine = make_engine(url)
    try:
        rows = list(_engine_rows(engine))
        replayed = {}
        with make_sessionmaker(engine)() as db:
            for session in db.query(TherapySession).all():
                log = [service._as_entry(e) for e in service.events_of(db, session_id=session.id)]
                machine, _ = replay(log)
                assert service.verify(db, session=session)["consistent"]
                replayed[session.id] = machine.to_json()
        return rows, replayed
    finally:
        engine.dispose()


def test_a_round_trip_gives_back_every_row_and_every_sessions_replay(
    clinic, settings, empty_target, tmp_path
):
    source = settings.resolved_database_url
    file = tmp_path / "clinic.backup"
    made = backup(source, file)
    assert made.rows["therapy_session"] == 2 and made.rows["session_event"] > 80
    restored = restore(empty_target, file)
    assert restored.rows == made.rows
    before, after = snapshot(source), snapshot(empty_target)
    assert after == before
    assert set(after[1]) == set(clinic.values())
    # New rows after a restore get new ids (PostgreSQL's sequences follow the restored rows).
    engine = make_engine(empty_target)
    with make_sessionmaker(engine)() as db, db.begin():
        clinician = db.execute(text("SELECT id FROM clinician")).scalar()
        db.execute(
            text("INSERT INTO patient (code, clinician_id, created_at) VALUES ('P-9', :c, :t)"),
            {"c": clinician, "t": T0},
        )
        ids = list(db.execute(text("SELECT id FROM patient ORDER BY id")).scalars())
    engine.dispose()
    assert len(set(ids)) == 3 and ids[-1] == 3


def test_restoring_over_data_needs_force_and_then_replaces_it(
    clinic, settings, tmp_path, client, alice
):
    source = settings.resolved_database_url
    file = tmp_path / "clinic.backup"
    backup(source, file)
    before = snapshot(source)
    patient_with_session(client, alice, "P-3", clock="live")  # made after the backup
    with pytest.raises(BackupError, match=r"not empty .*--force"):
        restore(source, file)
    assert len(snapshot(source)[1]) == 3  # nothing touched
    restore(source, file, force=True)
    assert snapshot(source) == before


def test_bad_files_are_refused_with_a_message(settings, tmp_path, clinic):
    source = settings.resolved_database_url
    file = tmp_path / "clinic.backup"
    backup(source, file)
    with pytest.raises(BackupError, match="exists"):
        backup(source, file)
    stranger = tmp_path / "notes.txt"
    stranger.write_text("hello")
    with pytest.raises(BackupError, match="not an Attune backup"):
        restore(source, stranger, force=True)
    with pytest.raises(BackupError, match="no backup file"):
        restore(source, tmp_path / "missing", force=True)


def test_a_damaged_logical_export_restores_nothing(settings, tmp_path, clinic, empty_target):
    if not settings.resolved_database_url.startswith("postgresql"):
        pytest.skip("logical exports are PostgreSQL's backups")
    file = tmp_path / "clinic.backup"
    backup(settings.resolved_database_url, file)
    lines = gzip.decompress(file.read_bytes()).splitlines()
    torn = tmp_path / "torn.backup"
    torn.write_bytes(gzip.compress(b"\n".join(lines[:-3]) + b'\n{"table": "x'))
    with pytest.raises(BackupError, match="damaged"):
        restore(empty_target, torn)
    assert snapshot(empty_target) == ([], {})  # all or nothing


def test_the_commands_say_what_they_did_and_fail_with_exit_2(
    settings, tmp_path, clinic, monkeypatch, capsys
):
    # In this process, as the command line calls main(): a new process would import the
    # whole app again for each command (seconds here).
    for name in [name for name in os.environ if name.startswith("ATTUNE_")]:
        monkeypatch.delenv(name)
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.resolved_database_url)
    monkeypatch.chdir(tmp_path)
    file = tmp_path / "b"
    assert main(["db", "backup", str(file)]) == 0
    made = capsys.readouterr()
    assert "2 sessions" in made.out, made.err
    assert main(["db", "restore", str(file)]) == 2
    again = capsys.readouterr()
    assert "--force" in again.err and "Traceback" not in again.err
    assert main(["db", "restore", str(file), "--force"]) == 0
    forced = capsys.readouterr()
    assert "restored" in forced.out, forced.err
    if os.path.isdir("/proc/self"):
        # A folder that holds no files (here /proc) used to end in sqlite3's traceback.
        with pytest.raises(SystemExit) as refused:
            main(["db", "backup", "/proc/attune.backup"])
        assert refused.value.code == 2
        err = capsys.readouterr().err
        assert "argument FILE: cannot write a file in /proc: " in err and "Traceback" not in err

"""The audit log: what it records, that admins alone read it, and that tampering shows."""

from __future__ import annotations

import threading

import pytest
from sqlalchemy import text

from app.audit.service import record
from app.cli import main
from app.db import make_engine, make_sessionmaker

PASSWORD = "correct-horse-battery"


def audit(client, headers, **params) -> list[dict]:
    response = client.get("/api/audit", headers=headers, params=params)
    assert response.status_code == 200, response.text
    return response.json()["items"]


def actions(entries: list[dict]) -> list[tuple[str, str, str | None]]:
    return [(e["actor"], e["action"], e["outcome"]) for e in reversed(entries)]


def verify(client, headers) -> dict:
    response = client.get("/api/audit/verify", headers=headers)
    assert response.status_code == 200, response.text
    return response.json()


def test_sign_ins_reads_and_overrides_are_recorded_and_the_chain_verifies(
    client, admin, alice, running
):
    patient = client.get(f"/api/patients/{running.created['patient_id']}", headers=alice)
    assert patient.status_code == 200
    running.control("override", parameters={"style": 2})
    assert client.get(f"/api/sessions/{running.id}/report?format=json", headers=alice).is_success
    entries = audit(client, admin)
    seen = actions(entries)
    assert ("root", "sign_in", "ok") in seen and ("alice", "sign_in", "ok") in seen
    by_action = {e["action"]: e for e in entries}
    assert by_action["session.create"]["target"] == f"session:{running.id}"
    assert by_action["session.create"]["detail"]["protocol"] == "tapus-exp1"
    assert by_action["patient.read"]["target"] == f"patient:{running.created['patient_id']}"
    assert by_action["session.override"]["detail"] == {"parameters": {"style": 2}}
    assert by_action["session.report"]["detail"]["format"] == "json"
    assert all(e["client"] == "testclient" for e in entries)
    assert verify(client, admin) == {
        "entries": len(entries),
        "intact": True,
        "broken_at": None,
        "reason": None,
        "head": entries[0]["hash"],
    }
    for older, newer in zip(entries[1:], entries, strict=False):
        assert newer["prev_hash"] == older["hash"] and newer["seq"] == older["seq"] + 1


def test_a_failed_sign_in_and_a_lockout_are_recorded_without_the_password(client, admin, make_user):
    make_user("alice")
    for _ in range(5):
        wrong = client.post("/api/auth/token", data={"username": "alice", "password": "guess-1234"})
        assert wrong.status_code == 401
    locked = client.post("/api/auth/token", data={"username": "alice", "password": PASSWORD})
    assert locked.status_code == 429
    entries = audit(client, admin)
    failed = [e for e in entries if e["outcome"] == "failed"]
    assert len(failed) == 5
    assert {(e["actor"], e["action"], e["detail"]["reason"]) for e in failed} == {
        ("alice", "sign_in", "wrong password")
    }
    assert entries[0]["outcome"] == "refused" and entries[0]["detail"] == {"reason": "locked"}
    assert "guess-1234" not in str(entries) and PASSWORD not in str(entries)
    assert verify(client, admin)["intact"]


def test_only_an_admin_reads_the_audit_log(client, alice):
    for path in ("/api/audit", "/api/audit/verify"):
        refused = client.get(path, headers=alice)
        assert refused.status_code == 403
        assert "only an admin can read the audit log" in refused.json()["detail"]
        assert client.get(path, headers={"Authorization": "Bearer nope"}).status_code == 401


def test_the_log_pages_back_by_cursor(client, admin, make_user):
    for name in ("amy", "ben", "cat", "dan", "eve"):
        make_user(name)  # each signs in: one entry each, after root's
    first = client.get("/api/audit", headers=admin, params={"limit": 3}).json()
    assert [e["seq"] for e in first["items"]] == [6, 5, 4]
    rest = client.get(
        "/api/audit", headers=admin, params={"limit": 3, "cursor": first["next_cursor"]}
    ).json()
    assert [e["seq"] for e in rest["items"]] == [3, 2, 1] and rest["next_cursor"] is None


def tamper(app, sql: str) -> None:
    with app.state.engine.begin() as connection:
        connection.execute(text(sql))


def cli(capsys, settings, monkeypatch, tmp_path, *argv: str) -> tuple[int, str]:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.database_url)
    code = main(["audit", *argv])
    return code, capsys.readouterr().out


def test_an_edited_entry_breaks_the_chain_at_its_seq(
    app, client, admin, make_user, settings, capsys, monkeypatch, tmp_path
):
    for name in ("amy", "ben", "cat"):
        make_user(name)
    head = audit(client, admin)[0]["hash"]
    assert cli(capsys, settings, monkeypatch, tmp_path, "verify") == (
        0,
        f"4 entries, chain intact (head {head})\n",
    )
    tamper(app, "UPDATE audit_entry SET actor = 'mallory' WHERE seq = 3")
    code, out = cli(capsys, settings, monkeypatch, tmp_path, "verify")
    assert code == 1
    assert out.startswith("chain broken at entry 3: entry 3 was altered")
    said = verify(client, admin)
    assert (said["intact"], said["broken_at"], said["entries"]) == (False, 3, 2)


def test_a_deleted_entry_breaks_the_chain(
    app, client, admin, make_user, settings, capsys, monkeypatch, tmp_path
):
    for name in ("amy", "ben", "cat", "dan"):
        make_user(name)
    tamper(app, "DELETE FROM audit_entry WHERE seq = 3")
    code, out = cli(capsys, settings, monkeypatch, tmp_path, "verify")
    assert code == 1 and "chain broken at entry 3: entry 3 is missing" in out
    # Renumbered to close the gap, the next entry no longer follows the one before it.
    tamper(app, "UPDATE audit_entry SET seq = seq - 1 WHERE seq > 3")
    said = verify(client, admin)
    assert said["broken_at"] == 3 and "does not follow" in said["reason"]


def test_audit_list_filters_by_actor_and_time(
    client, admin, alice, settings, capsys, monkeypatch, tmp_path
):
    code, out = cli(capsys, settings, monkeypatch, tmp_path, "list", "--actor", "alice")
    assert code == 0
    lines = out.splitlines()
    assert len(lines) == 1 and "alice  sign_in" in lines[0] and "testclient" in lines[0]
    code, out = cli(capsys, settings, monkeypatch, tmp_path, "list", "--since", "2999-01-01")
    assert (code, out) == (0, "")
    with pytest.raises(SystemExit) as wrong:
        main(["audit", "list", "--since", "soon"])
    assert wrong.value.code == 2
    assert "'soon' is not a date or time" in capsys.readouterr().err


def test_two_writers_appending_at_once_keep_one_chain(database_url):
    engine = make_engine(database_url)
    factory = make_sessionmaker(engine)
    start = threading.Barrier(2)

    def append(who: str) -> None:
        start.wait()
        for i in range(20):
            with factory() as db, db.begin():
                record(db, actor=who, action="test.append", target=f"n:{i}")

    threads = [threading.Thread(target=append, args=(who,)) for who in ("one", "two")]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    with factory() as db:
        from app.audit.service import verify as walk

        verdict = walk(db)
    engine.dispose()
    assert verdict.intact and verdict.entries == 40


def test_a_study_export_from_the_command_line_is_recorded_as_cli(
    client, admin, running, settings, capsys, monkeypatch, tmp_path
):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.database_url)
    assert main(["export", "study", "--out", str(tmp_path / "out")]) == 0
    latest = audit(client, admin)[0]
    assert (latest["actor"], latest["action"], latest["target"]) == ("cli", "study.export", "study")
    assert latest["detail"]["format"] == "csv" and "export" in latest["detail"]
    assert verify(client, admin)["intact"]

"""A smoke run of `attune bench ingest`: a few live sessions, their streams, the baseline."""

from __future__ import annotations

import json

from sqlalchemy import create_engine, text

from app.cli import main


def test_the_ingest_bench_drives_real_load_and_checks_the_totals(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["bench", "ingest", "--sessions", "2", "--rate", "4", "--seconds", "1", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    [[attune, bare]] = out["phases"]
    assert attune["sent"] == bare["sent"] == 8  # 2 sessions x 4/s x 1 s
    assert attune["errors"] == 0 and attune["accepted"] == 8
    assert out["server_total"] == out["sent"] == 8
    assert attune["stream_events"] == 8  # every event reached its dashboard stream
    assert attune["cpu_ms_per_request"] > 0 and bare["cpu_ms_per_request"] > 0


def test_the_bench_leaves_no_live_session_running_in_the_database_it_was_given(
    capsys, tmp_path, monkeypatch
):
    """Left running, a run's sessions would be ticked by the next run's server on it."""
    monkeypatch.chdir(tmp_path)
    url = f"sqlite:///{tmp_path / 'kept.db'}"
    args = ["--sessions", "2", "--rate", "2", "--seconds", "1", "--database-url", url, "--json"]
    assert main(["bench", "ingest", *args]) == 0
    assert json.loads(capsys.readouterr().out)["server_total"] == 4
    engine = create_engine(url)
    with engine.connect() as connection:
        statuses = connection.execute(text("SELECT status FROM therapy_session")).scalars()
        assert sorted(statuses) == ["finished", "finished"]
    engine.dispose()

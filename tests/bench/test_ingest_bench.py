"""A smoke run of `attune bench ingest`: a few live sessions, their streams, the baseline."""

from __future__ import annotations

import json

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

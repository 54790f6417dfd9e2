"""`attune bench list --export` runs end to end on a small history and prints its figures."""

from __future__ import annotations

import argparse

from app.bench.listing import run


def test_the_list_bench_streams_the_study_export_and_reports_its_memory(capsys):
    assert run(argparse.Namespace(sessions=[3], repeat=1, export=True)) == 0
    printed = capsys.readouterr().out
    assert "     3 sessions: first page of 50" in printed
    assert "study export:" in printed and "resident memory rose" in printed

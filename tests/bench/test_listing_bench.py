"""`attune bench list --export` runs end to end on a small history and prints its figures."""

from __future__ import annotations

import argparse

from sqlalchemy import create_engine, event, inspect

from app.bench.listing import _fill, _test_client, run
from app.main import create_app
from app.migrate import upgrade
from app.settings import Settings


def test_the_list_bench_streams_the_study_export_and_reports_its_memory(capsys):
    assert run(argparse.Namespace(sessions=[3], repeat=1, export=True, database_url=None)) == 0
    printed = capsys.readouterr().out
    assert "     3 sessions: first page of 50" in printed
    assert "study export:" in printed and "resident memory rose" in printed


def _plans(app, client, params) -> list[str]:
    """SQLite's plan for each statement GET /api/sessions runs on the session rows."""
    statements = []

    @event.listens_for(app.state.engine, "before_cursor_execute")
    def seen(_conn, _cursor, statement, parameters, _context, _many):
        if statement.startswith("SELECT") and "FROM therapy_session" in statement:
            statements.append((statement, parameters))

    client.get("/api/sessions", params=params).raise_for_status()
    event.remove(app.state.engine, "before_cursor_execute", seen)
    with app.state.engine.connect() as connection:
        return [
            " / ".join(row[3] for row in connection.exec_driver_sql(f"EXPLAIN QUERY PLAN {s}", p))
            for s, p in statements
        ]


def test_a_code_search_in_a_long_history_reads_the_patients_sessions_only(tmp_path):
    url = f"sqlite:///{tmp_path / 'list.db'}"
    upgrade(url)
    app = create_app(Settings(_env_file=None, database_url=url, data_dir=tmp_path))
    headers = _fill(app, 300)  # one clinician's year: the clinician says nothing about a row
    with _test_client()(app, headers=headers) as client:  # the server refreshes statistics
        page, count = _plans(app, client, {"q": "H-12"})
        assert "USING INDEX ix_therapy_session_patient_id" in page
        assert "USING INDEX ix_therapy_session_patient_id" in count
        # The working list's total is counted from an index, never from the rows.
        assert "COVERING INDEX" in _plans(app, client, {})[1]
        assert client.get("/api/sessions", params={"q": "H-12"}).json()["total"] == 11
    app.state.engine.dispose()


def test_the_list_bench_fills_an_empty_database_given_and_empties_it_again(capsys, tmp_path):
    url = f"sqlite:///{tmp_path / 'given.db'}"
    assert run(argparse.Namespace(sessions=[4], repeat=1, export=False, database_url=url)) == 0
    assert "     4 sessions: first page of 50" in capsys.readouterr().out
    engine = create_engine(url)
    assert inspect(engine).get_table_names() == []
    engine.dispose()

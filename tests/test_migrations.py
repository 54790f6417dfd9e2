"""Migrations: they match the models, each can be undone, and old schemas are refused."""

from __future__ import annotations

import contextlib
import os
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy.exc import IntegrityError

from app.cli import main
from app.db import NAMING_CONVENTION, make_engine
from app.main import create_app
from app.migrate import (
    DatabaseNotMigrated,
    alembic_config,
    current_revision,
    downgrade,
    head_revision,
    newest_revision,
    stored_revision,
    upgrade,
)
from app.models import Base
from app.settings import Settings

POSTGRES_URL = os.environ.get("ATTUNE_TEST_DATABASE_URL")
BACKENDS = ["sqlite", *(["postgresql"] if POSTGRES_URL else [])]


# --- helpers ---------------------------------------------------------------------------


def differences(url: str, metadata: sa.MetaData) -> list[Any]:
    """What autogenerate would write to bring the database at ``url`` to ``metadata``."""
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            return compare_metadata(context, metadata)
    finally:
        engine.dispose()


def index_definitions(engine: sa.Engine) -> list[tuple[str, str]]:
    """Every index as the database states it: the inspector skips expression indexes."""
    query = (
        "SELECT indexname, indexdef FROM pg_indexes WHERE schemaname = current_schema() "
        "AND tablename != 'alembic_version'"
        if engine.dialect.name == "postgresql"
        else "SELECT name, sql FROM sqlite_master WHERE type = 'index' AND sql IS NOT NULL "
        "AND tbl_name != 'alembic_version'"
    )
    with engine.connect() as connection:
        return sorted(tuple(row) for row in connection.exec_driver_sql(query))


def schema(url: str) -> dict[str, Any]:
    """Every table but alembic_version, with its columns, indexes, unique constraints and
    foreign keys; on PostgreSQL also the sequences."""
    engine = make_engine(url)
    try:
        inspector = sa.inspect(engine)
        found: dict[str, Any] = {}
        if engine.dialect.name == "postgresql":  # the sequences behind its SERIAL keys
            found["(sequences)"] = sorted(inspector.get_sequence_names())
        found["(index definitions)"] = index_definitions(engine)
        return found | {
            table: {
                "columns": sorted(
                    (c["name"], str(c["type"]), c["nullable"]) for c in inspector.get_columns(table)
                ),
                "indexes": sorted(
                    (i["name"], tuple(i["column_names"]), bool(i["unique"]))
                    for i in inspector.get_indexes(table)
                ),
                "unique": sorted(
                    (u["name"], tuple(u["column_names"]))
                    for u in inspector.get_unique_constraints(table)
                ),
                "foreign_keys": sorted(
                    (f["name"], tuple(f["constrained_columns"]), f["referred_table"])
                    for f in inspector.get_foreign_keys(table)
                ),
            }
            for table in inspector.get_table_names()
            if table != "alembic_version"
        }
    finally:
        engine.dispose()


def tables(url: str) -> set[str]:
    engine = make_engine(url)
    try:
        return set(sa.inspect(engine).get_table_names())
    finally:
        engine.dispose()


def stored_revisions(url: str) -> list[str]:
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            return list(connection.scalars(sa.text("SELECT version_num FROM alembic_version")))
    finally:
        engine.dispose()


def set_revision(url: str, revision: str | None) -> None:
    """Make the database claim ``revision`` (None: an empty alembic_version table)."""
    engine = make_engine(url)
    try:
        with engine.begin() as connection:
            connection.execute(sa.text("DELETE FROM alembic_version"))
            if revision is not None:
                connection.execute(
                    sa.text("INSERT INTO alembic_version (version_num) VALUES (:v)"),
                    {"v": revision},
                )
    finally:
        engine.dispose()


def settings_for(url: str, tmp_path: Path) -> Settings:
    return Settings(_env_file=None, database_url=url, data_dir=tmp_path, cookie_secure=False)


def revisions_in_order() -> list[str]:
    """Every migration, oldest first."""
    script = ScriptDirectory.from_config(alembic_config("sqlite://"))
    return [r.revision for r in reversed(list(script.walk_revisions("base", "heads")))]


@pytest.fixture(params=BACKENDS)
def empty_database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A database with no tables at all: a new SQLite file, or this run's spare PostgreSQL
    database, emptied after the test (tests/conftest.py; the shared `test` database is left
    alone)."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'fresh.db'}"
        return
    yield request.getfixturevalue("empty_postgres")


# --- the models and the migrations agree -------------------------------------------------


def test_models_and_migrations_do_not_drift(database_url):
    assert differences(database_url, Base.metadata) == []


def test_the_drift_check_reports_a_model_change_the_migrations_lack(database_url):
    """The check above can fail: a column, an index and a longer string the migrations do
    not have, added to a copy of the models, are each reported."""
    changed = sa.MetaData(naming_convention=NAMING_CONVENTION)
    for table in Base.metadata.sorted_tables:
        table.to_metadata(changed)
    patient = changed.tables["patient"]
    patient.append_column(sa.Column("nickname", sa.String(40), nullable=True))
    sa.Index("ix_patient_birth_year", patient.c.birth_year)
    changed.tables["session_event"].c.type.type = sa.String(200)

    found = differences(database_url, changed)

    kinds = [d[0] if isinstance(d, tuple) else d[0][0] for d in found]
    assert sorted(kinds) == ["add_column", "add_index", "modify_type"], found
    flat = [d if isinstance(d, tuple) else d[0] for d in found]
    added = next(d for d in flat if d[0] == "add_column")
    assert (added[2], added[3].name) == ("patient", "nickname")
    index = next(d for d in flat if d[0] == "add_index")
    assert index[1].name == "ix_patient_birth_year"
    retyped = next(d for d in flat if d[0] == "modify_type")
    assert (retyped[2], retyped[3]) == ("session_event", "type")
    # The unchanged models still give nothing: the differences are the edits, not noise.
    assert differences(database_url, Base.metadata) == []


# --- every migration has a real downgrade ------------------------------------------------


def test_every_migration_downgrades_to_the_schema_before_it(empty_database_url):
    url = empty_database_url
    revisions = revisions_in_order()
    assert revisions[-1] == head_revision()
    before = [schema(url)]
    assert not any(before[0].values())
    for revision in revisions:
        upgrade(url, revision)
        after = schema(url)
        assert after != before[-1], f"migration {revision} changes nothing"
        downgrade(url, "-1")
        assert schema(url) == before[-1], f"migration {revision}'s downgrade leaves changes"
        upgrade(url, revision)
        assert schema(url) == after, f"migration {revision} does not apply again the same"
        assert stored_revisions(url) == [revision]
        before.append(after)

    assert tables(url) == {t.name for t in Base.metadata.sorted_tables} | {"alembic_version"}
    downgrade(url, "base")
    assert tables(url) == {"alembic_version"}
    assert stored_revisions(url) == []
    upgrade(url)
    assert stored_revisions(url) == [head_revision()]
    assert differences(url, Base.metadata) == []


# --- the server refuses a database that is not migrated ----------------------------------


def test_create_app_refuses_a_database_without_the_schema(empty_database_url, tmp_path):
    with pytest.raises(DatabaseNotMigrated) as refused:
        create_app(settings_for(empty_database_url, tmp_path))
    assert "has no Attune schema yet" in str(refused.value)
    assert "`attune migrate`" in str(refused.value)


@pytest.mark.parametrize(
    ("revision", "says"),
    [
        (None, "has no Attune schema yet"),  # alembic_version emptied, e.g. stamped to base
        ("0000_older", "is at migration 0000_older"),
        ("ffff_unknown", "is at migration ffff_unknown"),
    ],
)
def test_create_app_refuses_an_outdated_database(empty_database_url, tmp_path, revision, says):
    upgrade(empty_database_url)
    set_revision(empty_database_url, revision)
    with pytest.raises(DatabaseNotMigrated) as refused:
        create_app(settings_for(empty_database_url, tmp_path))
    assert says in str(refused.value)
    assert "`attune migrate`" in str(refused.value)
    if revision is not None:
        assert f"this Attune needs {head_revision()}" in str(refused.value)

    set_revision(empty_database_url, head_revision())
    app = create_app(settings_for(empty_database_url, tmp_path))
    app.state.engine.dispose()


def test_the_servers_own_reading_of_the_revisions_is_alembics(empty_database_url):
    url = empty_database_url
    assert newest_revision() == head_revision() == revisions_in_order()[-1]
    engine = make_engine(url)
    try:
        assert stored_revision(engine) is None is current_revision(engine)  # no version table
        for revision in [revisions_in_order()[1], "head"]:
            upgrade(url, revision)
            assert stored_revision(engine) == current_revision(engine)
        assert stored_revision(engine) == head_revision()
        for claimed in (None, "ffff_unknown"):
            set_revision(url, claimed)
            assert stored_revision(engine) == current_revision(engine) == claimed
    finally:
        engine.dispose()


def test_a_server_on_sqlite_starts_without_loading_alembic_or_psycopg(tmp_path):
    url = f"sqlite:///{tmp_path / 'attune.db'}"
    upgrade(url)
    started = (
        "import sys; from app.main import create_app; from app.settings import Settings; "
        f"create_app(Settings(_env_file=None, database_url={url!r}, data_dir={str(tmp_path)!r}))"
        "; print(sorted({m.split('.')[0] for m in sys.modules} & {'alembic', 'psycopg'}))"
    )
    run = subprocess.run(
        [sys.executable, "-c", started], capture_output=True, text=True, timeout=300, check=True
    )
    assert run.stdout.strip() == "[]"


def test_serve_refuses_an_unmigrated_data_dir_until_migrate_runs(tmp_path, monkeypatch, capsys):
    data = tmp_path / "data"
    monkeypatch.chdir(tmp_path)  # no stray .env
    monkeypatch.delenv("ATTUNE_DATABASE_URL", raising=False)
    monkeypatch.setenv("ATTUNE_DATA_DIR", str(data))

    assert main(["serve"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("attune: error: the database sqlite:///")
    assert str(data / "attune.db") in err
    assert "`attune migrate`" in err

    assert main(["migrate"]) == 0
    out, err = capsys.readouterr()
    assert out.strip().endswith(f"is at migration {head_revision()}")
    engine = make_engine(f"sqlite:///{data / 'attune.db'}")
    assert current_revision(engine) == head_revision()
    engine.dispose()
    app = create_app(Settings())
    assert app.state.engine.url.database == str((data / "attune.db").resolve())
    app.state.engine.dispose()


# --- SQLite's settings -------------------------------------------------------------------


def test_sqlite_runs_in_wal_mode_with_foreign_keys_on(sqlite_template, tmp_path):
    path = tmp_path / "attune.db"
    path.write_bytes(sqlite_template.read_bytes())
    engine = make_engine(f"sqlite:///{path}", lock_timeout_seconds=2.5)
    try:
        with engine.connect() as connection:
            assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
            assert connection.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
            # Writers queue for the lock, but not for ever: then the request answers 503.
            assert connection.exec_driver_sql("PRAGMA busy_timeout").scalar() == 2500
        # Foreign keys are enforced, not just declared: a patient of no clinician is refused.
        with pytest.raises(IntegrityError, match="FOREIGN KEY"), engine.begin() as connection:
            connection.execute(
                sa.text(
                    "INSERT INTO patient (code, clinician_id, created_at) "
                    "VALUES ('P-1', 999, '2026-01-05 10:00:00')"
                )
            )
    finally:
        engine.dispose()
    # WAL is a property of the file: a plain connection sees it too.
    with contextlib.closing(sqlite3.connect(path)) as plain:
        assert plain.execute("PRAGMA journal_mode").fetchone()[0] == "wal"

"""Backing up and restoring a clinic's database, SQLite or PostgreSQL, without losing a row.

SQLite: the backup is a copy of the database made with SQLite's online backup API (the
server may keep running and writing; the copy is of one moment). PostgreSQL: a logical
export through the app, gzipped JSON lines: a header (format, migration, time) and every row
of every table, read in one REPEATABLE READ transaction (one moment, writers not blocked).
No pg_dump of a matching version is needed in the container. A restore refuses a database
that holds anything unless forced, and is all or nothing: one transaction (logical), or
SQLite's backup API copying every page. Either kind of backup restores into either database.
"""

from __future__ import annotations

import contextlib
import gzip
import json
import os
import shutil
import sqlite3
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import date, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, TypeDecorator, func, inspect, select, text
from sqlalchemy.engine import make_url

import app.models  # noqa: F401  (every table on Base.metadata)
from app.db import Base, make_engine, utcnow
from app.migrate import head_revision, upgrade

FORMAT = "attune-backup"
VERSION = 1
SQLITE_MAGIC = b"SQLite format 3\x00"
GZIP_MAGIC = b"\x1f\x8b"


class BackupError(Exception):
    """A backup or restore that cannot be done as asked; the message says why."""


@dataclass(frozen=True)
class Summary:
    """What a backup or restore moved: rows per table, and the migration it is at."""

    kind: str
    revision: str
    rows: dict[str, int]

    def describe(self) -> str:
        total = sum(self.rows.values())
        sessions = self.rows.get("therapy_session", 0)
        return f"{self.kind}: {total} rows ({sessions} sessions), migration {self.revision}"


def _sqlite_path(url: str) -> Path | None:
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        return None
    if not parsed.database or parsed.database == ":memory:":
        raise BackupError("an in-memory SQLite database cannot be backed up or restored")
    return Path(parsed.database)


def _revision(engine: Engine) -> str | None:
    if not inspect(engine).has_table("alembic_version"):
        return None
    with engine.connect() as connection:
        return connection.execute(text("SELECT version_num FROM alembic_version")).scalar()


def _counts(engine: Engine) -> dict[str, int]:
    present = set(inspect(engine).get_table_names())
    with engine.connect() as connection:
        return {
            table.name: connection.execute(select(func.count()).select_from(table)).scalar_one()
            for table in Base.metadata.sorted_tables
            if table.name in present
        }


def _plain(value: Any) -> Any:
    if isinstance(value, datetime | date):
        return value.isoformat()
    return value


def _typed(table, row: dict[str, Any]) -> dict[str, Any]:
    """A row read from JSON with its dates and times as the columns take them."""
    typed = {}
    for name, value in row.items():
        column = table.columns[name]
        # A TypeDecorator (UTCDateTime) says what it is through the type it decorates.
        kind_of = column.type.impl if isinstance(column.type, TypeDecorator) else column.type
        try:
            kind = kind_of.python_type
        except NotImplementedError:
            kind = None
        if value is not None and kind is datetime:
            value = datetime.fromisoformat(value)
        elif value is not None and kind is date:
            value = date.fromisoformat(value)
        typed[name] = value
    return typed


# --- backing up -----------------------------------------------------------------------------


def backup(url: str, file: Path) -> Summary:
    """Write a backup of the database at ``url`` to ``file`` (which must not exist)."""
    if file.exists():
        raise BackupError(f"{file} exists: give a new file name (a backup never overwrites)")
    if not file.parent.is_dir():
        raise BackupError(f"there is no folder {file.parent}")
    engine = make_engine(url)
    try:
        revision = _revision(engine)
        if revision is None:
            raise BackupError("the database has no Attune schema: nothing to back up")
        temporary = file.with_name(f".{file.name}.partial")
        try:
            path = _sqlite_path(url)
            if path is not None:
                _sqlite_backup(path, temporary)
                copy = make_engine(f"sqlite:///{temporary}")
                try:
                    rows = _counts(copy)
                finally:
                    copy.dispose()
                kind = "SQLite copy"
            else:
                rows = _logical_backup(engine, temporary, revision)
                kind = "logical export"
            os.replace(temporary, file)
        finally:
            temporary.unlink(missing_ok=True)
        return Summary(kind, revision, rows)
    finally:
        engine.dispose()


def _sqlite_backup(source: Path, target: Path) -> None:
    """Every page of ``source`` into ``target`` with SQLite's online backup API."""
    with (
        contextlib.closing(sqlite3.connect(source)) as src,
        contextlib.closing(sqlite3.connect(target)) as dst,
    ):
        src.backup(dst)


def _logical_backup(engine: Engine, file: Path, revision: str) -> dict[str, int]:
    rows: dict[str, int] = {}
    tables = Base.metadata.sorted_tables
    with (
        engine.connect().execution_options(isolation_level="REPEATABLE READ") as connection,
        gzip.open(file, "wt", encoding="utf-8") as out,
    ):
        header = {
            "format": FORMAT,
            "version": VERSION,
            "revision": revision,
            "made_at": utcnow().isoformat(),
            "tables": [t.name for t in tables],
        }
        out.write(json.dumps(header) + "\n")
        for table in tables:
            rows[table.name] = 0
            order = list(table.primary_key.columns)
            for row in connection.execute(select(table).order_by(*order)).mappings():
                record = {"table": table.name, "row": {k: _plain(v) for k, v in row.items()}}
                out.write(json.dumps(record, separators=(",", ":")) + "\n")
                rows[table.name] += 1
        out.flush()
        os.fsync(out.fileno())
    return rows


# --- restoring ------------------------------------------------------------------------------


def _kind_of(file: Path) -> str:
    if not file.is_file():
        raise BackupError(f"there is no backup file {file}")
    with file.open("rb") as f:
        head = f.read(16)
    if head == SQLITE_MAGIC:
        return "sqlite"
    if head.startswith(GZIP_MAGIC):
        return "logical"
    raise BackupError(
        f"{file} is not an Attune backup (neither a SQLite copy nor a logical export)"
    )


def _logical_revision(file: Path) -> str:
    """The migration a logical export was made at, from its header."""
    try:
        with gzip.open(file, "rt", encoding="utf-8") as stream:
            header = json.loads(stream.readline())
    except (OSError, EOFError, ValueError) as exc:
        raise BackupError(f"{file} is not an Attune backup: {exc}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise BackupError(f"{file} is not an Attune backup ({FORMAT} {VERSION})")
    if header.get("version") != VERSION:
        raise BackupError(f"{file} is a {FORMAT} of version {header.get('version')}, not {VERSION}")
    return header["revision"]


def _logical_rows(file: Path) -> Iterator[tuple[str, dict[str, Any]]]:
    number = 1
    try:
        with gzip.open(file, "rt", encoding="utf-8") as stream:
            stream.readline()
            for line in stream:
                number += 1
                record = json.loads(line)
                yield record["table"], record["row"]
    except (OSError, EOFError, ValueError, KeyError, TypeError):
        raise BackupError(f"{file} is damaged after line {number}: nothing restored") from None


def _engine_rows(engine: Engine) -> Iterator[tuple[str, dict[str, Any]]]:
    with engine.connect() as connection:
        for table in Base.metadata.sorted_tables:
            order = list(table.primary_key.columns)
            for row in connection.execute(select(table).order_by(*order)).mappings():
                yield table.name, {k: _plain(v) for k, v in row.items()}


def _refuse_unless_empty(url: str, force: bool) -> None:
    engine = make_engine(url)
    try:
        held = {name: n for name, n in _counts(engine).items() if n}
    finally:
        engine.dispose()
    if held and not force:
        what = ", ".join(f"{n} {name}" for name, n in held.items())
        raise BackupError(
            f"the database is not empty ({what}): restoring would replace all of it. Back it "
            "up first, then restore with --force"
        )


def restore(url: str, file: Path, *, force: bool = False) -> Summary:
    """Replace the database at ``url`` with the backup in ``file``; all or nothing."""
    kind = _kind_of(file)
    path = _sqlite_path(url)
    if (path is None or path.exists()) and _has_schema(url):
        _refuse_unless_empty(url, force)
    if kind == "sqlite" and path is not None:
        return _restore_sqlite_copy(file, path, url)
    with contextlib.ExitStack() as stack:
        if kind == "sqlite":
            # A SQLite copy into PostgreSQL: brought to the newest schema, then read row by row.
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory()))
            copy = folder / "backup.db"
            shutil.copy(file, copy)
            upgrade(f"sqlite:///{copy}")
            source = make_engine(f"sqlite:///{copy}")
            stack.callback(source.dispose)
            revision, rows = head_revision(), _engine_rows(source)
        else:
            revision, rows = _logical_revision(file), _logical_rows(file)
        if revision != head_revision():
            raise BackupError(
                f"the backup is at migration {revision}, this Attune at {head_revision()}: "
                "restore it with the Attune version that made it, then upgrade"
            )
        upgrade(url)
        return _load(url, rows, revision)


def _has_schema(url: str) -> bool:
    engine = make_engine(url)
    try:
        return _revision(engine) is not None
    finally:
        engine.dispose()


def _restore_sqlite_copy(file: Path, target: Path, url: str) -> Summary:
    target.parent.mkdir(parents=True, exist_ok=True)
    _sqlite_backup(file, target)  # every page, in one step: all or nothing
    upgrade(url)  # a copy made by an older Attune is brought up to date
    engine = make_engine(url)
    try:
        return Summary("SQLite copy", _revision(engine) or "?", _counts(engine))
    finally:
        engine.dispose()


def _load(url: str, rows: Iterator[tuple[str, dict[str, Any]]], revision: str) -> Summary:
    tables = {t.name: t for t in Base.metadata.sorted_tables}
    counts = dict.fromkeys(tables, 0)
    engine = make_engine(url)
    try:
        with engine.begin() as connection:
            for table in reversed(Base.metadata.sorted_tables):
                connection.execute(table.delete())
            batch: list[dict[str, Any]] = []
            current = None
            for name, row in rows:
                if name not in tables:
                    raise BackupError(f"the backup has a table {name!r} this Attune does not know")
                if name != current and batch:
                    connection.execute(tables[current].insert(), batch)
                    batch = []
                current = name
                batch.append(_typed(tables[name], row))
                counts[name] += 1
                if len(batch) >= 1000:
                    connection.execute(tables[name].insert(), batch)
                    batch = []
            if batch:
                connection.execute(tables[current].insert(), batch)
            if engine.dialect.name == "postgresql":
                _reset_sequences(connection)
        return Summary("logical restore", revision, counts)
    finally:
        engine.dispose()


def _reset_sequences(connection) -> None:
    """New rows after a restore get ids after the restored ones."""
    for table in Base.metadata.sorted_tables:
        key = list(table.primary_key.columns)
        if len(key) != 1 or key[0].type.python_type is not int:
            continue
        column = key[0].name
        connection.execute(
            text(
                f"SELECT setval(pg_get_serial_sequence('{table.name}', '{column}'), "
                f"COALESCE(MAX({column}), 1), MAX({column}) IS NOT NULL) FROM {table.name}"
            )
        )

"""Database engine, the declarative base, and the checks that the schema is migrated."""

from __future__ import annotations

import threading
from collections import deque
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import DateTime, MetaData, create_engine, event
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.orm import DeclarativeBase, sessionmaker
from sqlalchemy.types import TypeDecorator

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)


class UTCDateTime(TypeDecorator):
    """A timezone-aware UTC timestamp on every database (SQLite stores it naive)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("timestamps must be timezone-aware")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def utcnow() -> datetime:
    return datetime.now(UTC)


class DatabaseBusy(Exception):
    """The database cannot take this request now (no slot, no connection, a lock held)."""


class WriteTurns:
    """One writer at a time, in the order they asked: the turn passes to the longest waiting.

    A plain lock goes to whoever grabs it first, which is most often the thread that just
    let it go: the live tick, closing many sessions' windows one transaction each, kept the
    turn for all of them while the posts waiting behind it queued (p99 of hundreds of ms).
    """

    def __init__(self) -> None:
        self._guard = threading.Lock()
        self._held = False
        self._waiting: deque[threading.Lock] = deque()

    @property
    def waiting(self) -> int:
        return len(self._waiting)

    def acquire(self, timeout: float) -> bool:
        """Take the turn, waiting at most ``timeout`` seconds; False if it did not come."""
        with self._guard:
            if not self._held:
                self._held = True
                return True
            turn = threading.Lock()
            turn.acquire()
            self._waiting.append(turn)
        if turn.acquire(timeout=timeout):
            return True
        with self._guard:
            if turn in self._waiting:
                self._waiting.remove(turn)
                return False
        return True  # handed over just as the wait ran out: the turn is this writer's

    def release(self) -> None:
        with self._guard:
            if self._waiting:
                self._waiting.popleft().release()  # handed over: still held, by the next
            else:
                self._held = False


def make_engine(url: str, *, connections: int = 10, lock_timeout_seconds: float = 5.0) -> Engine:
    """An engine; SQLite gets WAL, foreign keys, and writers that queue instead of failing.

    Waits are bounded (a connection from the pool, a lock): past them the request fails
    fast with a 503 the client retries, rather than piling up behind the database.
    """
    parsed = make_url(url)
    pool = {
        "pool_size": connections,
        "max_overflow": connections,
        "pool_timeout": lock_timeout_seconds,
    }
    if parsed.get_backend_name() != "sqlite":
        milliseconds = int(lock_timeout_seconds * 1000)
        return create_engine(
            url,
            # No ping at checkout (a round trip a request, 1 of 8 a post): a connection the
            # server cut fails its first statement, SQLAlchemy then drops the whole pool, and
            # that request answers 503 with Retry-After (api/errors.py) for its client to resend.
            pool_pre_ping=False,
            **pool,
            connect_args={
                "connect_timeout": max(1, round(lock_timeout_seconds)),
                # A transaction left open (a crashed request) must not hold its locks forever.
                "options": f"-c lock_timeout={milliseconds} "
                "-c idle_in_transaction_session_timeout=60000",
            },
        )
    if parsed.database and parsed.database != ":memory:":
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    else:
        pool = {}  # an in-memory database lives in its one connection
    busy_ms = int(lock_timeout_seconds * 1000)
    engine = create_engine(
        url,
        connect_args={"check_same_thread": False, "timeout": lock_timeout_seconds},
        **pool,
    )

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let SQLAlchemy, not the driver, open transactions, so that BEGIN IMMEDIATE below
        # takes the write lock at the start: two requests then queue rather than deadlock.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute(f"PRAGMA busy_timeout={busy_ms}")
        cursor.close()

    # This process's writers queue for turns of their own before SQLite's lock: SQLite's busy
    # handler polls with sleeps of up to 100 ms, so a freed write lock idled while writers
    # slept, and under load the file's throughput fell to a fraction of what it can take.
    writers = WriteTurns()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Any) -> None:
        # Readers (see reader()) need no write lock: WAL lets them run beside a writer.
        if connection.get_execution_options().get(READ_ONLY):
            connection.exec_driver_sql("BEGIN")
            return
        if not writers.acquire(timeout=lock_timeout_seconds):
            raise DatabaseBusy(
                f"the database is busy: no write turn within {lock_timeout_seconds:g} s"
            )
        try:
            connection.exec_driver_sql("BEGIN IMMEDIATE")
        except BaseException:
            writers.release()
            raise
        connection.info[_WRITING] = True

    # SQLAlchemy fires these before it commits (rolls back), so each does the COMMIT
    # (ROLLBACK) itself before passing the turn on: else the next writer's BEGIN IMMEDIATE,
    # woken at once, meets SQLite's lock still held (the commit's fsync) and sleeps in the
    # busy handler (1, 2, 5, 10 ms...) however soon the lock frees. The driver's own call
    # after it is then a no-op (no transaction is open).
    @event.listens_for(engine, "commit")
    def _on_commit(connection: Any) -> None:
        if connection.info.pop(_WRITING, False):
            try:
                connection.exec_driver_sql("COMMIT")  # a failure is SQLAlchemy's error (503)
            finally:
                writers.release()

    @event.listens_for(engine, "rollback")
    def _on_rollback(connection: Any) -> None:
        if connection.info.pop(_WRITING, False):
            try:
                if not connection.invalidated:
                    # A no-op where SQLite already rolled back (after an I/O error, say).
                    connection.connection.dbapi_connection.rollback()
            finally:
                writers.release()

    # A connection given back (or lost) mid-transaction, with no rollback through it.
    @event.listens_for(engine, "reset")
    @event.listens_for(engine, "invalidate")
    def _on_abandoned(_dbapi_connection: Any, record: Any, _why: Any) -> None:
        if record.info.pop(_WRITING, False):
            writers.release()

    return engine


_WRITING = "attune_writing"


READ_ONLY = "attune_read_only"


def reader(engine: Engine) -> Engine:
    """The same engine for transactions that only read (on SQLite: no write lock)."""
    return engine.execution_options(**{READ_ONLY: True})


def make_sessionmaker(engine: Engine) -> sessionmaker:
    return sessionmaker(engine, expire_on_commit=False, autoflush=True)


# Rows per index that SQLite's ANALYZE reads: statistics good enough for a plan in a few
# milliseconds, where reading a year's event log whole takes a quarter of a second.
ANALYSIS_LIMIT = 1000


def refresh_statistics(engine: Engine) -> None:
    """Bring SQLite's query planner statistics up to date (PostgreSQL's autovacuum does its own)."""
    # Without them SQLite guesses that a clinician's sessions are a few, and a code search read
    # every one of a year's sessions to find a patient's (app/sessions/listing.py).
    if engine.dialect.name != "sqlite":
        return
    with engine.begin() as connection:
        connection.exec_driver_sql(f"PRAGMA analysis_limit={ANALYSIS_LIMIT}")
        connection.exec_driver_sql("ANALYZE")

"""SQLite writers of one process take turns on a lock of their own (app/db.py): however a
write ends, the next one gets its turn, and one that cannot get it in time is refused."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from sqlalchemy import event, text

from app.db import DatabaseBusy, WriteTurns, make_engine, make_sessionmaker

INSERT = text("INSERT INTO t (x) VALUES (1)")


@pytest.fixture
def factory(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path / 'turns.db'}", lock_timeout_seconds=0.3)
    factory = make_sessionmaker(engine)
    with factory() as db, db.begin():
        db.execute(text("CREATE TABLE t (x INTEGER)"))
    yield factory
    engine.dispose()


def write_elsewhere(factory) -> None:
    """A write from another thread, as another request's would be."""

    def write() -> None:
        with factory() as db, db.begin():
            db.execute(INSERT)

    with ThreadPoolExecutor(1) as pool:
        pool.submit(write).result()


def rows(factory) -> int:
    with factory() as db:
        return db.scalar(text("SELECT count(*) FROM t"))


def test_every_way_a_write_ends_hands_the_turn_on(factory):
    with factory() as db, db.begin():
        db.execute(INSERT)  # committed
    write_elsewhere(factory)
    with factory() as db:
        db.execute(INSERT)
        db.rollback()  # rolled back
    write_elsewhere(factory)
    with pytest.raises(RuntimeError), factory() as db, db.begin():
        db.execute(INSERT)
        raise RuntimeError("the request failed")
    write_elsewhere(factory)
    db = factory()
    db.execute(INSERT)
    db.close()  # closed without a commit or a rollback
    write_elsewhere(factory)
    assert rows(factory) == 1 + 4  # the committed one and the four from elsewhere


def test_a_writer_that_cannot_get_its_turn_in_time_is_refused_as_busy(factory):
    with factory() as db, db.begin():
        db.execute(INSERT)
        with pytest.raises(DatabaseBusy, match="no write turn"):
            write_elsewhere(factory)
    write_elsewhere(factory)  # and once the turn is free, the next one writes
    assert rows(factory) == 2


def test_the_next_writer_finds_the_file_unlocked_when_its_turn_comes(tmp_path):
    # SQLAlchemy tells of a commit before making it: a turn passed on then met SQLite's lock
    # still held, and the next writer slept in SQLite's busy handler (1, 2, 5 ms...).
    engine = make_engine(f"sqlite:///{tmp_path / 'turns.db'}", lock_timeout_seconds=5)
    factory = make_sessionmaker(engine)
    with factory() as db, db.begin():
        db.execute(text("CREATE TABLE t (x INTEGER)"))

    @event.listens_for(engine, "connect")
    def never_wait(dbapi_connection, _record) -> None:
        # A writer that meets the file locked fails at once instead of polling for it.
        dbapi_connection.execute("PRAGMA busy_timeout=0")

    engine.dispose()  # every connection from here on never waits
    me, refused = threading.current_thread(), []

    @event.listens_for(engine, "commit")
    def linger(_connection) -> None:
        # After app/db.py's own listener: this writer is slow to finish its commit.
        if threading.current_thread() is me:
            time.sleep(0.3)

    def second_write() -> None:
        try:
            with factory() as db, db.begin():
                db.execute(INSERT)
        except Exception as exc:
            refused.append(exc)

    second = threading.Thread(target=second_write)
    with factory() as db, db.begin():
        db.execute(INSERT)
        second.start()
        time.sleep(0.2)  # the second writer waits for its turn before this one commits
    second.join()
    assert refused == []
    assert rows(factory) == 2
    engine.dispose()


def _until(condition) -> None:
    while not condition():
        time.sleep(0.001)


def test_the_turn_goes_to_the_longest_waiting_writer_not_the_one_that_let_it_go():
    # The live tick closes session after session, one transaction each: with a plain lock it
    # took the turn back at once every time, and the posts waiting behind it queued.
    turns, order = WriteTurns(), []

    def write(name: str) -> None:
        assert turns.acquire(timeout=5)
        order.append(name)
        turns.release()

    assert turns.acquire(timeout=5)  # the tick's first close
    first, second = (threading.Thread(target=write, args=(n,)) for n in ("post 1", "post 2"))
    first.start()
    _until(lambda: turns.waiting == 1)
    second.start()
    _until(lambda: turns.waiting == 2)
    turns.release()
    assert turns.acquire(timeout=5)  # the tick's next close, at once
    order.append("tick")
    turns.release()
    first.join()
    second.join()
    assert order == ["post 1", "post 2", "tick"]


def test_a_writer_whose_wait_runs_out_leaves_the_queue():
    turns = WriteTurns()
    assert turns.acquire(timeout=5)
    assert not turns.acquire(timeout=0.05)
    assert turns.waiting == 0
    turns.release()
    assert turns.acquire(timeout=0.05)  # the turn is free again

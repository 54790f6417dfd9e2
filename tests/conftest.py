"""Databases for the API tests: a freshly migrated one per test, SQLite and (if set) PostgreSQL."""

from __future__ import annotations

import gc
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from playwright.sync_api import Playwright, sync_playwright
from sqlalchemy import Engine, create_engine, text
from sqlalchemy.engine import make_url

from app.devices.scale.simulator import ScaleSimulator, SimulatorSettings, pty_simulator
from app.migrate import upgrade
from app.models import Base

POSTGRES_URL = os.environ.get("ATTUNE_TEST_DATABASE_URL")
BACKENDS = ["sqlite", *(["postgresql"] if POSTGRES_URL else [])]


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish() -> None:
    """Collect the run's garbage now, and keep what is left out of every later collection."""
    # An xdist worker's last words are its session's end; the controller then asks it to
    # exit and, 5 s later, execnet interrupts it with SIGINT. After that point pytest still
    # collects garbage (the unraisable-exception check, twice): over a worker's 350 000-560 000
    # live objects, 1.5-2.4 s a pass on a loaded machine. Past 5 s, the KeyboardInterrupt
    # landed in a weakref callback: "PytestUnraisableExceptionWarning: Exception ignored in:
    # WeakKeyDictionary.remove ... KeyboardInterrupt". Here (inside the worker's session end,
    # before it reports) the one long pass runs; gc.freeze() leaves the later ones only the
    # few objects made after it.
    gc.collect()
    gc.freeze()


@pytest.fixture(scope="session")
def playwright() -> Iterator[Playwright]:
    """One Playwright per test process: its sync API cannot run inside another one's.

    The browser tests spread over the xdist workers like the others: each worker that runs
    one starts its own Chromium (its own profile) once and keeps it, and serves on a port of
    its own (tests/ui/conftest.py), so two run side by side.
    """
    with sync_playwright() as started:
        yield started


@pytest.fixture(scope="session")
def sqlite_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One SQLite file migrated by Alembic; every test gets a copy of it."""
    path = tmp_path_factory.mktemp("template") / "attune.db"
    upgrade(f"sqlite:///{path}")
    return path


@contextmanager
def _own_database(suffix: str) -> Iterator[str]:
    """A database of this test process's own on the PostgreSQL server, dropped at the end.

    Made beside the one ATTUNE_TEST_DATABASE_URL names, named by the process (one per pytest
    or xdist worker), so that two runs at once (a developer's and CI's) never touch each
    other's tables. Dropping a database waits for a checkpoint of the whole server (seconds,
    a minute when the server is busy): done once a run, never once a test.
    """
    assert POSTGRES_URL is not None
    base = make_url(POSTGRES_URL)
    assert base.get_backend_name() == "postgresql"
    name = f"{base.database}_run_{os.getpid()}{suffix}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    yield base.set(database=name).render_as_string(hide_password=False)
    with admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    admin.dispose()


@pytest.fixture(scope="session")
def own_postgres_database():
    """own_postgres_database(suffix) -> a context manager giving a database of this test
    process's own (empty, dropped after): for a server the other tests must not truncate."""
    if POSTGRES_URL is None:
        pytest.skip("set ATTUNE_TEST_DATABASE_URL to a PostgreSQL server (several workers need it)")
    return _own_database


@pytest.fixture(scope="session")
def postgres_migrated() -> Iterator[str]:
    """This run's PostgreSQL database, migrated by Alembic."""
    with _own_database("") as url:
        upgrade(url)
        yield url


@pytest.fixture(scope="session")
def _postgres_engine(postgres_migrated: str) -> Iterator[Engine]:
    """One pool for emptying the run's database before each test; pinged at checkout, as
    the server's is not, since tests cut the database's connections (test_overload.py)."""
    engine = create_engine(postgres_migrated, pool_pre_ping=True)
    yield engine
    engine.dispose()


@pytest.fixture(scope="session")
def _postgres_spare() -> Iterator[str]:
    with _own_database("_spare") as url:
        yield url


@pytest.fixture
def empty_postgres(_postgres_spare: str) -> Iterator[str]:
    """A PostgreSQL database with nothing in it (to restore or migrate into), emptied after."""
    yield _postgres_spare
    engine = create_engine(_postgres_spare, isolation_level="AUTOCOMMIT")
    with engine.connect() as connection:
        connection.execute(text("DROP SCHEMA public CASCADE"))
        connection.execute(text("CREATE SCHEMA public"))
    engine.dispose()


# Every sequence of the schema back to its start, as TRUNCATE ... RESTART IDENTITY does.
RESTART_SEQUENCES = """
SELECT setval(s.seqrelid, s.seqstart, false) FROM pg_sequence s
JOIN pg_class c ON c.oid = s.seqrelid JOIN pg_namespace n ON n.oid = c.relnamespace
WHERE n.nspname = current_schema()
"""


def _empty_tables(engine: Engine) -> None:
    """Empty every table and restart the ids: DELETE, since a test leaves a few rows and
    TRUNCATE makes new files for every table (half a second here, against a few ms)."""
    with engine.begin() as connection:
        for table in reversed(Base.metadata.sorted_tables):
            connection.execute(table.delete())
        connection.execute(text(RESTART_SEQUENCES))


@pytest.fixture(params=BACKENDS)
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A migrated, empty database for one test."""
    if request.param == "sqlite":
        path = tmp_path / "attune.db"
        shutil.copy(request.getfixturevalue("sqlite_template"), path)
        yield f"sqlite:///{path}"
        return
    _empty_tables(request.getfixturevalue("_postgres_engine"))
    yield request.getfixturevalue("postgres_migrated")


@pytest.fixture
def settings(database_url: str, tmp_path: Path):
    from app.settings import Settings

    return Settings(
        _env_file=None,
        database_url=database_url,
        data_dir=tmp_path,
        cookie_secure=False,
        live_tick_seconds=0.2,
    )


@pytest.fixture
def app(settings):
    from app.main import create_app

    return create_app(settings)


@pytest.fixture
def client(app):
    from fastapi.testclient import TestClient

    with TestClient(app) as test_client:
        yield test_client


PASSWORD = "correct-horse-battery"


@pytest.fixture(scope="session")
def password_hash_cost(quick_password_hashing):
    """The hash cost the tests' settings choose, read once: Settings() reads the environment
    and its files, which account after account need not do again."""
    from app.accounts.passwords import configured_cost

    return configured_cost()


@pytest.fixture
def make_user(app, client, password_hash_cost):
    """make_user(username, role="clinician") -> Authorization headers for a new account."""
    from app.accounts import service

    def make(username: str, role: str = "clinician") -> dict[str, str]:
        with app.state.sessionmaker() as db, db.begin():
            service.create_clinician(
                db, username=username, password=PASSWORD, role=role, hash_cost=password_hash_cost
            )
        response = client.post("/api/auth/token", data={"username": username, "password": PASSWORD})
        assert response.status_code == 200, response.text
        return {"Authorization": f"Bearer {response.json()['access_token']}"}

    return make


@pytest.fixture
def alice(make_user) -> dict[str, str]:
    return make_user("alice")


@pytest.fixture
def bob(make_user) -> dict[str, str]:
    return make_user("bob")


@pytest.fixture
def admin(make_user) -> dict[str, str]:
    return make_user("root", role="admin")


@pytest.fixture(autouse=True, scope="session")
def quick_password_hashing() -> Iterator[None]:
    """Argon2 at its real cost takes ~0.15 s a hash here; the tests are not about its cost.

    Set in the environment, so the servers and commands the tests start hash quickly too.
    """
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("ATTUNE_PASSWORD_HASH_COST", "quick")
        yield


@pytest.fixture
def scale() -> Iterator[tuple[ScaleSimulator, str]]:
    """A simulated balance on a pty, settling in 50 ms: (simulator, slave path)."""
    simulator, path = pty_simulator(SimulatorSettings(settle_seconds=0.05, seed=3))
    simulator.start()
    yield simulator, path
    simulator.close()

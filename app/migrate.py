"""Schema migrations with Alembic: apply them, and tell whether a database is up to date."""

from __future__ import annotations

import warnings
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy.engine import Engine, make_url

MIGRATIONS = Path(__file__).resolve().parents[1] / "migrations"


class DatabaseNotMigrated(RuntimeError):
    """The database's schema is missing or older than this version of Attune."""


def alembic_config(url: str) -> Config:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return config


def upgrade(url: str, revision: str = "head") -> None:
    with warnings.catch_warnings():
        # SQLite's batch migrations reflect the patient table, whose lower(code) index
        # SQLAlchemy cannot reflect; the index itself is untouched (tests/test_migrations.py).
        warnings.filterwarnings("ignore", message="Skipped unsupported reflection of expression")
        command.upgrade(alembic_config(url), revision)


def migrate(url: str) -> str:
    """Bring the database to the newest migration; the line that says so (without password)."""
    upgrade(url)
    return f"{make_url(url).render_as_string(hide_password=True)} is at migration {head_revision()}"


def downgrade(url: str, revision: str) -> None:
    command.downgrade(alembic_config(url), revision)


def head_revision() -> str:
    return ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()


def current_revision(engine: Engine) -> str | None:
    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def check_migrated(engine: Engine) -> None:
    """Refuse a database that is not at the newest migration, naming the command to run."""
    current, head = current_revision(engine), head_revision()
    if current == head:
        return
    where = engine.url.render_as_string(hide_password=True)
    if current is None:
        raise DatabaseNotMigrated(
            f"the database {where} has no Attune schema yet; run `attune migrate` first"
        )
    raise DatabaseNotMigrated(
        f"the database {where} is at migration {current}, this Attune needs {head}; "
        "run `attune migrate`"
    )

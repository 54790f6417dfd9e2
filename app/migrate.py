"""Schema migrations with Alembic: apply them, and tell whether a database is up to date.

The server only asks the second (check_migrated), and does so without loading Alembic: it
reads the version table and the migration files' `revision` lines itself (Alembic, its
migration scripts and their imports cost a start-up about a second here), and asks Alembic
only when what it reads is not one plain line of history.
"""

from __future__ import annotations

import ast
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from sqlalchemy import inspect, text
from sqlalchemy.engine import Engine, make_url

if TYPE_CHECKING:
    from alembic.config import Config

MIGRATIONS = Path(__file__).resolve().parents[1] / "migrations"
VERSION_TABLE = "alembic_version"  # Alembic's default, which migrations/env.py keeps
# A migration file's own id and its parent's, as migrations/script.py.mako writes them.
_REVISION_LINE = re.compile(r"^(revision|down_revision)\b[^=\n]*=(.*)$", re.MULTILINE)


class DatabaseNotMigrated(RuntimeError):
    """The database's schema is missing or older than this version of Attune."""


def alembic_config(url: str) -> Config:
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return config


def upgrade(url: str, revision: str = "head") -> None:
    with warnings.catch_warnings():
        # SQLite's batch migrations reflect the patient table, whose lower(code) index
        # SQLAlchemy cannot reflect; the index itself is untouched (tests/test_migrations.py).
        warnings.filterwarnings("ignore", message="Skipped unsupported reflection of expression")
        from alembic import command

        command.upgrade(alembic_config(url), revision)


def migrate(url: str) -> str:
    """Bring the database to the newest migration; the line that says so (without password)."""
    upgrade(url)
    return f"{make_url(url).render_as_string(hide_password=True)} is at migration {head_revision()}"


def downgrade(url: str, revision: str) -> None:
    from alembic import command

    command.downgrade(alembic_config(url), revision)


def head_revision() -> str:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()


def current_revision(engine: Engine) -> str | None:
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def stored_revision(engine: Engine) -> str | None:
    """current_revision, read from the version table without Alembic."""
    with engine.connect() as connection:
        if not inspect(connection).has_table(VERSION_TABLE):
            return None
        stored = connection.execute(text(f"SELECT version_num FROM {VERSION_TABLE}")).all()
    if len(stored) > 1:  # branches: Alembic says what is wrong
        return current_revision(engine)
    return stored[0][0] if stored else None


def newest_revision() -> str:
    """head_revision, read from the migration files' revision lines without Alembic."""
    revisions, parents = set(), set()
    for path in (MIGRATIONS / "versions").glob("*.py"):
        lines = dict(_REVISION_LINE.findall(path.read_text()))
        try:
            revision = ast.literal_eval(lines["revision"].strip())
            parent = ast.literal_eval(lines["down_revision"].strip())
        except (KeyError, ValueError, SyntaxError):
            return head_revision()  # not as our template writes them: Alembic reads it
        revisions.add(revision)
        parents.update(parent if isinstance(parent, tuple) else [parent])
    heads = revisions - parents
    return heads.pop() if len(heads) == 1 else head_revision()


def check_migrated(engine: Engine) -> None:
    """Refuse a database that is not at the newest migration, naming the command to run."""
    current, head = stored_revision(engine), newest_revision()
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

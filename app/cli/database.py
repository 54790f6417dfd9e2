"""The clinic database a command works in: the settings' one, at the newest migration."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import TYPE_CHECKING

from app.arguments import CommandError

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

    from app.settings import Settings


@contextlib.contextmanager
def migrated_db(settings: Settings | None = None) -> Iterator[Session]:
    """One transaction, committed when the block ends; refusals become a CommandError."""
    # Imported here: SQLAlchemy, Alembic and the settings are the commands' that open a
    # database, not every `attune` start's.
    from app.db import make_engine, make_sessionmaker
    from app.errors import DomainError
    from app.migrate import DatabaseNotMigrated, check_migrated
    from app.operations.startup import load_settings

    settings = settings or load_settings()
    engine = make_engine(settings.resolved_database_url)
    try:
        check_migrated(engine)
        with make_sessionmaker(engine)() as db, db.begin():
            yield db
    except (DatabaseNotMigrated, DomainError) as exc:
        raise CommandError(str(exc)) from None
    finally:
        engine.dispose()

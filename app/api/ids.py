"""Row ids as the API takes them: whole numbers within the database's integer range."""

from __future__ import annotations

from typing import Annotated

from fastapi import Path

# PostgreSQL's INTEGER (SQLAlchemy's Integer primary keys): a larger id names no row.
MAX_ID = 2**31 - 1


def id_in_path(what: str) -> object:
    """A path id, 1 to MAX_ID: anything else is a 422, never a database error."""
    return Annotated[int, Path(ge=1, le=MAX_ID, description=f"the {what}'s id")]

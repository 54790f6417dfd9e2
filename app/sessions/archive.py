"""Archiving: the clinic files away a session it is done with, and can bring it back.

A flag on the session's row, not an entry in its log: the log tells what happened in the
therapy session (replayed, verified, reported), while archiving is the clinic's filing,
done after the fact, undone at will, and allowed once the log has closed.
"""

from __future__ import annotations

from datetime import datetime

from app.errors import Conflict
from app.sessions.models import TherapySession

# Not started, or over: a session in progress stays in the clinic's list.
ARCHIVABLE = ("created", "finished", "aborted")


def archive(session: TherapySession, *, now: datetime) -> None:
    """Hide the session from the default list; archiving it again changes nothing."""
    if session.status not in ARCHIVABLE:
        raise Conflict(
            f"session {session.id} is {session.status}: a session in progress cannot be "
            "archived; stop or abort it first"
        )
    if session.archived_at is None:
        session.archived_at = now


def unarchive(session: TherapySession) -> None:
    """Show the session in the default list again."""
    session.archived_at = None

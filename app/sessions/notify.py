"""A committed change reaches the streams: this worker's hand over the entries themselves;
across workers on PostgreSQL, the change NOTIFYs its session id and sequence number, and every
worker LISTENs and wakes its streams of that session, which read the log.

The NOTIFY is sent inside the transaction that appends, so PostgreSQL delivers it only if
that transaction commits; the entries are handed over only once it has. SQLite has no such
channel: other workers' streams poll instead.
"""

from __future__ import annotations

import asyncio
import logging

import psycopg
from sqlalchemy import event, text
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session

from app.sessions.hub import Hub, sent
from app.sessions.models import SessionEvent
from app.sessions.schemas import EventRead

CHANNEL = "attune_session"
log = logging.getLogger("attune")
HUB = "attune_hub"  # Session.info: this worker's hub (the app's sessionmaker sets it)
_APPENDED = "attune_appended"  # Session.info: this transaction's new entries, by session
_HANDED = "attune_handed"  # Session.info: the last seq handed to each session's streams


def announce(
    db: Session, *, session_id: int, seq: int, events: list[SessionEvent] | None = None
) -> None:
    """Tell every worker, once this transaction commits, that the session's log grew."""
    if db.get_bind().dialect.name == "postgresql":
        db.execute(
            text("SELECT pg_notify(:channel, :payload)"),
            {"channel": CHANNEL, "payload": f"{session_id}:{seq}"},
        )
    if events and HUB in db.info:
        db.info.setdefault(_APPENDED, {}).setdefault(session_id, []).extend(events)


@event.listens_for(Session, "after_commit")
def _hand_over(db: Session) -> None:
    appended = db.info.pop(_APPENDED, None)
    if not appended:
        return
    hub: Hub = db.info[HUB]
    for session_id, events in appended.items():
        if not hub.watched(session_id):
            continue  # no stream open here; one that opens reads the log first
        entries = [
            sent(EventRead.model_validate(e, from_attributes=True).model_dump(mode="json"))
            for e in events
        ]
        hub.publish(session_id, entries)
        db.info.setdefault(_HANDED, {})[session_id] = entries[-1].seq


@event.listens_for(Session, "after_rollback")
def _forget(db: Session) -> None:
    db.info.pop(_APPENDED, None)


def handed(db: Session, session_id: int) -> int | None:
    """The last seq this request's commit handed to the session's streams, if it did."""
    return db.info.get(_HANDED, {}).get(session_id)


def listens(url: str) -> bool:
    return make_url(url).get_backend_name() == "postgresql"


async def listen(url: str, hub: Hub) -> None:
    """Wake this worker's streams on every NOTIFY; reconnects when the connection drops."""
    dsn = make_url(url).set(drivername="postgresql").render_as_string(hide_password=False)
    while True:
        try:
            async with await psycopg.AsyncConnection.connect(dsn, autocommit=True) as connection:
                await connection.execute(f"LISTEN {CHANNEL}")
                async for notice in connection.notifies():
                    session_id, _, seq = notice.payload.partition(":")
                    if session_id.isdigit():
                        hub.notify(int(session_id), int(seq) if seq.isdigit() else None)
        except (OSError, psycopg.Error):
            log.warning("LISTEN %s lost its connection; reconnecting in 1 s", CHANNEL)
            await asyncio.sleep(1.0)

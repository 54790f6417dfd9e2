"""Across workers on PostgreSQL: a committed change NOTIFYs its session id and sequence
number; every worker LISTENs and wakes its streams of that session, which read the log.

The NOTIFY is sent inside the transaction that appends, so PostgreSQL delivers it only if
that transaction commits. SQLite has no such channel: its workers' streams poll instead.
"""

from __future__ import annotations

import asyncio
import logging

import psycopg
from sqlalchemy import text
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session

from app.sessions.hub import Hub

CHANNEL = "attune_session"
log = logging.getLogger("attune")


def announce(db: Session, *, session_id: int, seq: int) -> None:
    """Tell every worker, once this transaction commits, that the session's log grew."""
    if db.get_bind().dialect.name == "postgresql":
        db.execute(
            text("SELECT pg_notify(:channel, :payload)"),
            {"channel": CHANNEL, "payload": f"{session_id}:{seq}"},
        )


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
                    session_id, _, _seq = notice.payload.partition(":")
                    if session_id.isdigit():
                        hub.notify(int(session_id))
        except (OSError, psycopg.Error):
            log.warning("LISTEN %s lost its connection; reconnecting in 1 s", CHANNEL)
            await asyncio.sleep(1.0)

"""A committed change reaches the streams: this worker's hand over the entries themselves;
across workers on PostgreSQL, the change NOTIFYs its session id and sequence number with the
entries as the streams send them (when they fit in a notification), and every worker LISTENs
and hands them to its streams of that session, or has those read the log when they do not
follow on (or did not fit).

The NOTIFY is sent inside the transaction that appends, so PostgreSQL delivers it only if
that transaction commits; the entries are handed over only once it has. SQLite has no such
channel: other workers' streams poll instead. A committed sign-out makes this worker's streams
re-check their sign-ins at once (hub.SignIns); other workers' re-check within a second.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Callable
from typing import Any

from sqlalchemy import event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session

from app.accounts.service import SIGNED_OUT
from app.sessions.hub import Hub, Sent, sent
from app.sessions.schemas import EventRead

CHANNEL = "attune_session"
log = logging.getLogger("attune")
PAYLOAD = 7900  # bytes; PostgreSQL refuses a notification of 8000 or more
HUB = "attune_hub"  # Session.info: this worker's hub (the app's sessionmaker sets it)
_APPENDED = "attune_appended"  # Session.info: this transaction's new entries, by session
_HANDED = "attune_handed"  # Session.info: the last seq handed to each session's streams


def announce(
    db: Session, *, session_id: int, seq: int, events: list[dict[str, Any]] | None = None
) -> str | None:
    """Tell this worker's streams, once this transaction commits, that the session's log grew;
    on PostgreSQL, the NOTIFY payload for every worker, which the caller sends in this
    transaction (service.append_log: with the row's UPDATE, a round trip less a post)."""
    postgresql = db.get_bind().dialect.name == "postgresql"
    hub: Hub | None = db.info.get(HUB)
    if not events or not (postgresql or (hub is not None and hub.watched(session_id))):
        entries = []
    else:  # serialised once, for this worker's streams and the others'
        entries = [
            sent(EventRead.model_validate(e, from_attributes=True).model_dump(mode="json"))
            for e in events
        ]
    if entries and hub is not None:
        db.info.setdefault(_APPENDED, {}).setdefault(session_id, []).extend(entries)
    return payload(session_id, seq, entries) if postgresql else None


def payload(session_id: int, seq: int, entries: list[Sent]) -> str:
    """``id:seq``, then the entries one a line (JSON has no raw newline) if they fit."""
    head = f"{session_id}:{seq}"
    full = "\n".join([head, *(e.data for e in entries)])
    return full if len(full.encode()) < PAYLOAD else head


def received(
    text: str, wanted: Callable[[int, int | None], bool] | None = None
) -> tuple[int, int | None, list[Sent]] | None:
    """A notification's session id, seq and entries; None if not ours or not ``wanted``."""
    # ``wanted(session_id, seq)`` false: this worker has no use for it, its entries go unread.
    head, _, rest = text.partition("\n")
    session_id, _, seq = head.partition(":")
    if not session_id.isdigit():
        return None
    known = int(seq) if seq.isdigit() else None
    if wanted is not None and not wanted(int(session_id), known):
        return None
    entries = []
    for line in rest.split("\n") if rest else ():
        entry = json.loads(line)
        entries.append(Sent(entry["seq"], entry["type"], line))
    return int(session_id), known, entries


@event.listens_for(Session, "after_commit")
def _hand_over(db: Session) -> None:
    appended: dict[int, list[Sent]] = db.info.pop(_APPENDED, None) or {}
    hub: Hub | None = db.info.get(HUB)
    for session_id, entries in appended.items():
        if hub is not None and hub.watched(session_id):
            # (no stream open here: one that opens reads the log first)
            hub.publish(session_id, entries)
            db.info.setdefault(_HANDED, {})[session_id] = entries[-1].seq
    if db.info.pop(SIGNED_OUT, False) and hub is not None:
        hub.signed_out()


@event.listens_for(Session, "after_rollback")
def _forget(db: Session) -> None:
    db.info.pop(_APPENDED, None)
    db.info.pop(SIGNED_OUT, None)


def handed(db: Session, session_id: int) -> int | None:
    """The last seq this request's commit handed to the session's streams, if it did."""
    return db.info.get(_HANDED, {}).get(session_id)


def listens(url: str) -> bool:
    return make_url(url).get_backend_name() == "postgresql"


async def listen(url: str, hub: Hub) -> None:
    """Wake this worker's streams on every NOTIFY; reconnects when the connection drops."""
    import psycopg  # PostgreSQL's only: a server on SQLite never loads it

    dsn = make_url(url).set(drivername="postgresql").render_as_string(hide_password=False)
    while True:
        try:
            async with await psycopg.AsyncConnection.connect(dsn, autocommit=True) as connection:
                await connection.execute(f"LISTEN {CHANNEL}")
                async for notice in connection.notifies():
                    # Every worker gets every session's NOTIFY; only one whose streams of the
                    # session lack its entries reads them (its own commits handed them over).
                    got = received(notice.payload, hub.behind)
                    if got is None:
                        continue
                    session_id, seq, entries = got
                    if entries:
                        hub.publish(session_id, entries)
                    else:
                        hub.notify(session_id, seq)
        except (OSError, psycopg.Error):
            log.warning("LISTEN %s lost its connection; reconnecting in 1 s", CHANNEL)
            await asyncio.sleep(1.0)

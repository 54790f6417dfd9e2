"""Appending to the audit chain, reading it, and checking that nobody has rewritten it."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import select, text
from sqlalchemy.orm import Session

from app.audit.models import AuditEntry
from app.db import utcnow

GENESIS = "0" * 64  # what the first entry's prev_hash is
OK, FAILED, REFUSED = "ok", "failed", "refused"
# Any constant: the advisory lock that makes appends to the chain one at a time on PostgreSQL.
CHAIN_LOCK = 0x41756469  # "Audi"


def canonical(entry: AuditEntry) -> bytes:
    """The bytes an entry's hash covers: every column but the hash, in a fixed form."""
    fields = {
        "seq": entry.seq,
        "at": entry.at.astimezone(UTC).isoformat(timespec="microseconds"),
        "actor": entry.actor,
        "action": entry.action,
        "target": entry.target,
        "outcome": entry.outcome,
        "client": entry.client,
        "detail": entry.detail,
        "prev_hash": entry.prev_hash,
    }
    return json.dumps(fields, sort_keys=True, separators=(",", ":")).encode()


def entry_hash(entry: AuditEntry) -> str:
    return hashlib.sha256(canonical(entry)).hexdigest()


def _lock_chain(db: Session) -> None:
    # SQLite has one writer at a time already (BEGIN IMMEDIATE); PostgreSQL needs the lock,
    # held to the transaction's end, or two workers could both extend the same head.
    if db.get_bind().dialect.name == "postgresql":
        db.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": CHAIN_LOCK})


def record(
    db: Session,
    *,
    actor: str,
    action: str,
    target: str | None = None,
    outcome: str = OK,
    client: str | None = None,
    detail: dict[str, Any] | None = None,
) -> AuditEntry:
    """Append an entry in ``db``'s transaction: it is kept only if that transaction commits."""
    _lock_chain(db)
    head = db.execute(
        select(AuditEntry.seq, AuditEntry.hash).order_by(AuditEntry.seq.desc()).limit(1)
    ).first()
    entry = AuditEntry(
        seq=head.seq + 1 if head else 1,
        at=utcnow(),
        actor=actor[:64],
        action=action,
        target=target,
        outcome=outcome,
        client=client[:64] if client else None,
        # Round-tripped through JSON now, so the hash covers what the database gives back.
        detail=json.loads(json.dumps(detail or {}, allow_nan=False)),
        prev_hash=head.hash if head else GENESIS,
    )
    entry.hash = entry_hash(entry)
    db.add(entry)
    db.flush()
    return entry


def record_apart(factory: Callable[[], Session], **fields: Any) -> None:
    """Append in a short transaction of its own: for what must be kept though the request fails."""
    with factory() as db, db.begin():
        record(db, **fields)


@dataclass(frozen=True)
class Verdict:
    """What walking the chain found: how many entries held, and the first that did not."""

    entries: int
    broken_at: int | None
    reason: str | None
    head: str

    @property
    def intact(self) -> bool:
        return self.broken_at is None


def _in_order(db: Session, batch: int) -> Iterator[AuditEntry]:
    last = 0
    while True:
        rows = list(
            db.scalars(
                select(AuditEntry)
                .where(AuditEntry.seq > last)
                .order_by(AuditEntry.seq)
                .limit(batch)
            )
        )
        if not rows:
            return
        yield from rows
        last = rows[-1].seq
        db.expunge_all()  # a long chain is walked in constant memory


def verify(db: Session, *, batch: int = 1000) -> Verdict:
    """Walk the chain from the first entry; stop at the first that is missing or altered."""
    expected, prev, count = 1, GENESIS, 0
    for entry in _in_order(db, batch):
        if entry.seq != expected:
            return Verdict(count, expected, f"entry {expected} is missing", prev)
        if entry.prev_hash != prev:
            return Verdict(
                count, entry.seq, f"entry {entry.seq} does not follow the one before", prev
            )
        if entry_hash(entry) != entry.hash:
            return Verdict(count, entry.seq, f"entry {entry.seq} was altered", prev)
        prev, expected, count = entry.hash, expected + 1, count + 1
    return Verdict(count, None, None, prev)


def entries(
    db: Session,
    *,
    limit: int,
    before: int | None = None,
    since: datetime | None = None,
    actor: str | None = None,
) -> list[AuditEntry]:
    """Entries newest first: those before seq ``before``, at or after ``since``, by ``actor``."""
    query = select(AuditEntry).order_by(AuditEntry.seq.desc()).limit(limit)
    if before is not None:
        query = query.where(AuditEntry.seq < before)
    if since is not None:
        query = query.where(AuditEntry.at >= since)
    if actor is not None:
        query = query.where(AuditEntry.actor == actor)
    return list(db.scalars(query))

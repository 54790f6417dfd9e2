"""Session machines kept between the requests that change them, so a request need not rebuild
its session's machine from the stored state (Thompson's restore grows with the windows).

A machine is kept once the transaction that stored it commits (one that rolls back keeps
nothing). A kept machine whose session has since grown (another worker appended) is caught
up by feeding it the inputs logged after it, as replaying the log does: the machine is
deterministic, so that gives what a rebuild from the stored state gives, at the cost of the
new entries only. Anything else (a state changed without an entry, entries the machine does
not reproduce) rebuilds from the state. The stored state stays the cache of record;
replaying the log still gives it exactly.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from datetime import datetime

from sqlalchemy import event, select
from sqlalchemy.orm import Session, object_session

from app.adaptation.errors import AdaptationError
from app.sessions.entry_types import INPUTS, apply_input
from app.sessions.machine import SessionMachine
from app.sessions.models import SessionEvent, TherapySession

KEPT = 2000  # machines, the least recently stored dropped first
CATCH_UP = 200  # entries at most; a machine further behind is rebuilt from the state

_Key = tuple[str, int]
_Kept = tuple[int, datetime, SessionMachine]
_kept: OrderedDict[_Key, _Kept] = OrderedDict()
_lock = threading.Lock()
_STORED = "attune_machines"  # Session.info: machines this transaction stored, kept at commit


def _key(db: Session, session: TherapySession) -> _Key:
    # Two databases in one process (tests, an import) may both have a session 1.
    return str(db.get_bind().url), session.id


def _db(session: TherapySession) -> Session:
    db = object_session(session)
    assert db is not None
    return db


def take(session: TherapySession, rebuild: Callable[[TherapySession], SessionMachine]):
    """The machine of a session locked for a change: the kept one, caught up, or rebuilt."""
    db = _db(session)
    with _lock:
        kept = _kept.pop(_key(db, session), None)
    if kept is not None:
        seq, updated_at, machine = kept
        if (seq, updated_at) == (session.last_seq, session.updated_at):
            return machine
        if seq < session.last_seq <= seq + CATCH_UP and caught_up(db, session, seq, machine):
            return machine
    return rebuild(session)


def keeps(url: str, session_id: int) -> bool:
    """Whether this process keeps a machine of the session (one it stored last, here)."""
    with _lock:
        return (url, session_id) in _kept


def caught_up(db: Session, session: TherapySession, seq: int, machine: SessionMachine) -> bool:
    """Feed ``machine`` (the session at ``seq``) the inputs logged since; False if what it
    produces is not the log (then the machine is spoilt: rebuild)."""
    logged = list(
        db.execute(
            select(SessionEvent.seq, SessionEvent.type, SessionEvent.at, SessionEvent.data)
            .where(SessionEvent.session_id == session.id, SessionEvent.seq > seq)
            .order_by(SessionEvent.seq)
        )
    )
    produced: list[str] = []
    try:
        for _, type, at, data in logged:
            if type in INPUTS:
                produced.extend(e.type for e in apply_input(machine, type, at, data))
    except AdaptationError:
        return False
    return produced == [type for _, type, _, _ in logged] and logged[-1][0] == session.last_seq


def stored(session: TherapySession) -> SessionMachine | None:
    """The machine this transaction stored with the session's row as it is now, if any: a
    control's answer reads it instead of rebuilding one (the transaction holds the row)."""
    db = _db(session)
    kept = db.info.get(_STORED, {}).get(_key(db, session))
    return kept[2] if kept and kept[:2] == (session.last_seq, session.updated_at) else None


def keep(session: TherapySession, machine: SessionMachine) -> None:
    """Keep ``machine`` as the one stored with the session's row as it is now, once this
    transaction commits."""
    db = _db(session)
    db.info.setdefault(_STORED, {})[_key(db, session)] = (
        session.last_seq,
        session.updated_at,
        machine,
    )


@event.listens_for(Session, "after_commit")
def _keep_committed(db: Session) -> None:
    stored: dict[_Key, _Kept] = db.info.pop(_STORED, None) or {}
    with _lock:
        for key, kept in stored.items():
            _kept[key] = kept
            _kept.move_to_end(key)
        while len(_kept) > KEPT:
            _kept.popitem(last=False)


@event.listens_for(Session, "after_rollback")
def _forget(db: Session) -> None:
    db.info.pop(_STORED, None)

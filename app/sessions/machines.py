"""Session machines kept between the requests that change them, so a request need not rebuild
its session's machine from the stored state (Thompson's restore grows with the windows).

A kept machine is used only while the session's row still says what the machine was stored
with (the same last sequence number and update time): a change by another worker, or a
transaction that rolled back, makes it stale and the machine is rebuilt from the state.
The stored state stays the cache of record; replaying the log still gives it exactly.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from datetime import datetime

from sqlalchemy.orm import object_session

from app.sessions.machine import SessionMachine
from app.sessions.models import TherapySession

KEPT = 2000  # machines, the least recently stored dropped first

_Key = tuple[str, int]
_kept: OrderedDict[_Key, tuple[int, datetime, SessionMachine]] = OrderedDict()
_lock = threading.Lock()


def _key(session: TherapySession) -> _Key:
    # Two databases in one process (tests, an import) may both have a session 1.
    db = object_session(session)
    assert db is not None
    return str(db.get_bind().url), session.id


def take(session: TherapySession, rebuild: Callable[[TherapySession], SessionMachine]):
    """The machine of a session locked for a change: the kept one if current, else rebuilt."""
    key = _key(session)
    with _lock:
        kept = _kept.pop(key, None)
    if kept is not None and kept[:2] == (session.last_seq, session.updated_at):
        return kept[2]
    return rebuild(session)


def keep(session: TherapySession, machine: SessionMachine) -> None:
    """Keep ``machine`` as the one stored with the session's row as it is now."""
    with _lock:
        key = _key(session)
        _kept[key] = (session.last_seq, session.updated_at, machine)
        _kept.move_to_end(key)
        while len(_kept) > KEPT:
            _kept.popitem(last=False)

"""Live fan-out within one process: wake the streams of a session when its log grows."""

from __future__ import annotations

import asyncio
import threading
from collections import defaultdict


class Hub:
    """Streams wait on a session id; a committed change notifies it.

    Notifications carry only the id: a stream reads the new entries from the database,
    which is also how it catches up after a reconnect or a change made by another worker
    (streams poll as well, so nothing is missed across processes).
    """

    def __init__(self) -> None:
        self._waiters: dict[int, set[tuple[asyncio.AbstractEventLoop, asyncio.Event]]] = (
            defaultdict(set)
        )
        self._lock = threading.Lock()

    def notify(self, session_id: int) -> None:
        with self._lock:
            waiters = list(self._waiters.get(session_id, ()))
        for loop, event in waiters:
            loop.call_soon_threadsafe(event.set)

    async def wait(self, session_id: int, timeout: float) -> None:
        """Return when the session changes, or after ``timeout`` seconds."""
        entry = (asyncio.get_running_loop(), asyncio.Event())
        with self._lock:
            self._waiters[session_id].add(entry)
        try:
            await asyncio.wait_for(entry[1].wait(), timeout)
        except TimeoutError:
            pass
        finally:
            with self._lock:
                self._waiters[session_id].discard(entry)

"""Live fan-out within one process: one database read per change, shared by every stream.

A session with streams open has one Feed. This worker's commits hand their entries to the
feed directly (notify.py); another worker's NOTIFY, the hub's one poll query for all sessions,
or a commit that does not follow on from what the feed holds makes the feed read the log once
from the last sequence number it holds; every stream of the session then takes the new entries
from the feed's buffer. Notifications carry only ids: the log stays the truth, and a stream that has
fallen behind the buffer (or resumes with Last-Event-ID) reads its own way back.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

BUFFER = 1000  # entries a feed keeps for its streams
Reader = Callable[[int, int], Awaitable[list[dict[str, Any]]]]  # (session id, after) -> entries
Checker = Callable[[list[str]], Awaitable[set[str]]]  # token hashes -> those still signed in
Latest = Callable[[list[int]], Awaitable[dict[int, int]]]  # session ids -> their last seq


@dataclass
class Sent:
    """One log entry as a stream sends it: serialised once for all of its listeners."""

    seq: int
    type: str
    data: str


def sent(entry: dict[str, Any]) -> Sent:
    return Sent(entry["seq"], entry["type"], json.dumps(entry))


@dataclass
class Feed:
    """A session's new log entries, read once for all of its streams."""

    session_id: int
    seq: int
    read: Reader
    poll_seconds: float
    buffer: list[Sent] = field(default_factory=list)
    listeners: int = 0
    _woken: asyncio.Event = field(default_factory=asyncio.Event)
    _dirty: bool = False
    _reading: bool = False

    async def refresh(self) -> None:
        """Read what the log gained; a change during the read makes one more read."""
        if self._reading:
            self._dirty = True
            return
        self._reading = True
        try:
            while True:
                self._dirty = False
                entries = await self.read(self.session_id, self.seq)
                self._add([sent(e) for e in entries if e["seq"] > self.seq])
                if not self._dirty and len(entries) < 500:
                    return
        finally:
            self._reading = False

    def _add(self, entries: list[Sent]) -> None:
        if entries:
            self.buffer.extend(entries)
            del self.buffer[:-BUFFER]
            self.seq = self.buffer[-1].seq
            woken, self._woken = self._woken, asyncio.Event()
            woken.set()

    def publish(self, entries: list[Sent]) -> bool:
        """Take entries this worker committed; False if they do not follow on (read the log)."""
        if not entries or entries[-1].seq <= self.seq:
            return True
        if self._reading or entries[0].seq != self.seq + 1:
            return False
        self._add(entries)
        return True

    def after(self, last: int) -> list[Sent] | None:
        """The buffered entries after ``last``; None when the buffer no longer reaches back."""
        if self.seq <= last:
            return []
        if not self.buffer or self.buffer[0].seq > last + 1:
            return None
        return [s for s in self.buffer if s.seq > last]

    async def wait(self, last: int) -> None:
        """Until the feed has entries after ``last`` (or its poll period has passed)."""
        if self.seq > last:  # it read them while the stream was busy elsewhere
            return
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._woken.wait(), self.poll_seconds)


class SignIns:
    """Streams' sign-in re-checks, asked together: one query answers every stream waiting."""

    # A stream asks before it delivers; its answer comes from a query begun after it asked,
    # so a sign-out committed before the question is always seen.

    def __init__(self, check: Checker) -> None:
        self.check = check
        self._waiting: list[tuple[str, asyncio.Future[bool]]] = []
        self._task: asyncio.Task | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    async def still(self, token_hash: str) -> bool:
        loop = asyncio.get_running_loop()
        if self._loop is not loop:  # a test client may run the same app in several loops
            self._loop, self._waiting, self._task = loop, [], None
        future = loop.create_future()
        self._waiting.append((token_hash, future))
        if self._task is None or self._task.done():
            self._task = asyncio.ensure_future(self._answer())
        return await future

    async def _answer(self) -> None:
        while self._waiting:
            asked, self._waiting = self._waiting, []
            try:
                valid = await self.check(sorted({token_hash for token_hash, _ in asked}))
            except Exception as exc:  # each stream fails as it would have alone
                for _, future in asked:
                    if not future.done():
                        future.set_exception(exc)
                continue
            for token_hash, future in asked:
                if not future.done():
                    future.set_result(token_hash in valid)


class Hub:
    """The feeds of the sessions that have streams open in this process.

    Changes this worker commits, and (on PostgreSQL) other workers' NOTIFYs, wake feeds at
    once. As a safety net, and for other workers on SQLite, one query every poll period
    asks for the last sequence numbers of every watched session, and only feeds that fell
    behind read their log.
    """

    def __init__(self, poll_seconds: float = 1.0) -> None:
        self.poll_seconds = poll_seconds
        self.sign_ins: SignIns | None = None  # the first stream sets it up (router.py)
        self._feeds: dict[int, Feed] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._lock = threading.Lock()
        self._poller: asyncio.Task | None = None
        self._refreshing: set[asyncio.Task] = set()

    def _refresh(self, feed: Feed) -> None:
        # Held until done: the event loop keeps only weak references to its tasks.
        task = asyncio.ensure_future(feed.refresh())
        self._refreshing.add(task)
        task.add_done_callback(self._refreshing.discard)

    async def _poll(self, latest: Latest) -> None:
        while True:
            await asyncio.sleep(self.poll_seconds)
            with self._lock:
                feeds = dict(self._feeds)
            if not feeds:
                continue
            with contextlib.suppress(Exception):  # the next period tries again
                for session_id, seq in (await latest(list(feeds))).items():
                    if seq > feeds[session_id].seq:
                        self._refresh(feeds[session_id])

    def notify(self, session_id: int, seq: int | None = None) -> None:
        """The session's log grew (committed), to ``seq`` if known; callable from any thread."""
        with self._lock:
            feed, loop = self._feeds.get(session_id), self._loop
        if feed is not None and loop is not None and (seq is None or seq > feed.seq):
            loop.call_soon_threadsafe(self._refresh_to, feed, seq)

    def _refresh_to(self, feed: Feed, seq: int | None) -> None:
        if seq is None or seq > feed.seq:
            self._refresh(feed)

    def watched(self, session_id: int) -> bool:
        """Whether a stream of the session is open in this process."""
        with self._lock:
            return session_id in self._feeds

    def publish(self, session_id: int, entries: list[Sent]) -> None:
        """Hand entries this worker committed to the session's streams; from any thread."""
        with self._lock:
            feed, loop = self._feeds.get(session_id), self._loop
        if feed is not None and loop is not None:
            loop.call_soon_threadsafe(self._publish, feed, entries)

    def _publish(self, feed: Feed, entries: list[Sent]) -> None:
        if not feed.publish(entries):
            self._refresh(feed)

    def join(self, session_id: int, seq: int, read: Reader, latest: Latest) -> Feed:
        """The session's feed for one more stream (made at ``seq`` if it is the first)."""
        with self._lock:
            loop = asyncio.get_running_loop()
            if self._loop is not loop or self._poller is None or self._poller.done():
                self._loop, self._poller = loop, loop.create_task(self._poll(latest))
            feed = self._feeds.get(session_id)
            if feed is None:
                feed = Feed(session_id, seq, read, self.poll_seconds)
                self._feeds[session_id] = feed
            feed.listeners += 1
        return feed

    def leave(self, feed: Feed) -> None:
        with self._lock:
            feed.listeners -= 1
            if feed.listeners == 0 and self._feeds.get(feed.session_id) is feed:
                del self._feeds[feed.session_id]

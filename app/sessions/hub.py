"""Live fan-out within one process: one database read per change, shared by every stream.

A session with streams open has one Feed. This worker's commits hand their entries to the
feed directly (notify.py); another worker's NOTIFY, the hub's one poll query for all sessions,
or a commit that does not follow on from what the feed holds makes the feed read the log once
from the last sequence number it holds; every stream of the session then takes the new entries
from the feed's buffer, each entry encoded once for all of them. Notifications carry only ids:
the log stays the truth, and a stream that has fallen behind the buffer (or resumes with
Last-Event-ID) reads its own way back. An idle stream costs nothing: it wakes only when its
feed has entries, or when a sign-in of this worker's streams has ended (SignIns).
"""

from __future__ import annotations

import asyncio
import bisect
import contextlib
import functools
import json
import operator
import threading
import time
from collections import Counter
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

from sse_starlette.event import ServerSentEvent

BUFFER = 1000  # entries a feed keeps for its streams
RECHECK_SECONDS = 1.0  # an open stream's sign-in is asked after at least this often
RETRY_MS = 1000  # after a server restart the browser comes back within a second
Reader = Callable[[int, int], Awaitable[list[dict[str, Any]]]]  # (session id, after) -> entries
Checker = Callable[[list[str]], Awaitable[set[str]]]  # token hashes -> those still signed in
Latest = Callable[[list[int]], Awaitable[dict[int, int]]]  # session ids -> their last seq


@dataclass
class Sent:
    """One log entry as a stream sends it: serialised once for all of its listeners."""

    seq: int
    type: str
    data: str

    @functools.cached_property
    def frame(self) -> bytes:
        """The Server-Sent Event's bytes, encoded by the first stream that sends it."""
        event = ServerSentEvent(self.data, id=str(self.seq), event=self.type, retry=RETRY_MS)
        return event.encode()


def sent(entry: dict[str, Any]) -> Sent:
    return Sent(entry["seq"], entry["type"], json.dumps(entry))


_SEQ = operator.attrgetter("seq")


@dataclass
class Feed:
    """A session's new log entries, read once for all of its streams."""

    session_id: int
    seq: int
    read: Reader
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
            self.wake()

    def wake(self) -> None:
        """Every stream waiting on the feed looks again (for entries, or at its sign-in)."""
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
        return self.buffer[bisect.bisect_right(self.buffer, last, key=_SEQ) :]

    async def wait(self, last: int) -> None:
        """Until the feed has entries after ``last``, or is woken for the sign-ins."""
        if self.seq > last:  # it read them while the stream was busy elsewhere
            return
        await self._woken.wait()


class SignIns:
    """The open streams' sign-ins, re-checked together, not per delivery.

    One query every ``seconds`` asks after the sign-in of every stream open in this worker;
    a stream delivers on that answer while it is fresh (begun under two periods ago) and no
    sign-out has been committed in this worker since it began. So a sign-out here ends the
    streams before they send anything committed after it; one on another worker, or an
    expiry, ends them within a period (docs/security.md).
    """

    def __init__(
        self, check: Checker, wake: Callable[[], None], seconds: float = RECHECK_SECONDS
    ) -> None:
        self.check, self.wake, self.seconds = check, wake, seconds
        self._sign_outs = 0  # committed in this worker; counted from any thread
        self._lock = threading.Lock()
        self._reset(None)

    def _reset(self, loop: asyncio.AbstractEventLoop | None) -> None:
        # A test client may run the same app in several loops, one after another.
        self._loop = loop
        self._open: Counter[str] = Counter()  # token hash -> its streams open
        self._valid: dict[str, tuple[float, int]] = {}  # hash -> its answer's start, sign-outs
        self._waiting: list[tuple[str, asyncio.Future[bool]]] = []
        self._answering: asyncio.Task | None = None
        self._rechecking: asyncio.Task | None = None

    def open(self, token_hash: str) -> None:
        """A stream of this sign-in opens: it is re-checked until its last stream closes."""
        loop = asyncio.get_running_loop()
        if self._loop is not loop:
            self._reset(loop)
        self._open[token_hash] += 1
        if self._rechecking is None or self._rechecking.done():
            self._rechecking = loop.create_task(self._recheck())

    def close(self, token_hash: str) -> None:
        self._open[token_hash] -= 1
        if self._open[token_hash] <= 0:
            del self._open[token_hash]
            self._valid.pop(token_hash, None)

    def signed_out(self) -> None:
        """A sign-in ended in this worker (committed): every answer begun before is stale."""
        with self._lock:
            self._sign_outs += 1

    def fresh(self, token_hash: str) -> bool:
        """Whether the sign-in was found valid recently enough to deliver on, no query."""
        answer = self._valid.get(token_hash)
        return (
            answer is not None
            and answer[1] == self._sign_outs
            and time.monotonic() - answer[0] < 2 * self.seconds
        )

    async def still(self, token_hash: str) -> bool:
        """Whether the sign-in is valid: the fresh answer, or a query begun after asking."""
        if self.fresh(token_hash):
            return True
        loop = asyncio.get_running_loop()
        if self._loop is not loop:
            self._reset(loop)
        future = loop.create_future()
        self._waiting.append((token_hash, future))
        if self._answering is None or self._answering.done():
            self._answering = asyncio.ensure_future(self._answer())
        return await future

    async def _ask(self, hashes: list[str]) -> set[str]:
        began, sign_outs = time.monotonic(), self._sign_outs
        valid = await self.check(hashes)
        for token_hash in hashes:
            if token_hash not in valid:
                self._valid.pop(token_hash, None)
            elif token_hash in self._open:
                self._valid[token_hash] = (began, sign_outs)
        return valid

    async def _answer(self) -> None:
        # Those who ask while a query runs wait for the next one: each answer is from a query
        # begun after its question, so a sign-out committed before the question is seen.
        while self._waiting:
            asked, self._waiting = self._waiting, []
            try:
                valid = await self._ask(sorted({token_hash for token_hash, _ in asked}))
            except Exception as exc:  # each stream fails as it would have alone
                for _, future in asked:
                    if not future.done():
                        future.set_exception(exc)
                continue
            for token_hash, future in asked:
                if not future.done():
                    future.set_result(token_hash in valid)

    async def _recheck(self) -> None:
        while self._open:
            await asyncio.sleep(self.seconds)
            hashes = sorted(self._open)
            try:
                valid = await self._ask(hashes)
            except Exception:  # the streams ask themselves as their answers go stale
                valid = set()
            if not valid.issuperset(hashes):
                self.wake()  # the signed-out streams end; the others wait again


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

    def behind(self, session_id: int, seq: int | None) -> bool:
        """Whether a stream of the session open here lacks entry ``seq`` (None: any entry)."""
        # Asked on the event loop, where feeds take their entries.
        with self._lock:
            feed = self._feeds.get(session_id)
        return feed is not None and (seq is None or seq > feed.seq)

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
                feed = Feed(session_id, seq, read)
                self._feeds[session_id] = feed
            feed.listeners += 1
        return feed

    def wake(self) -> None:
        """Every stream in this process looks again; on the event loop."""
        with self._lock:
            feeds = list(self._feeds.values())
        for feed in feeds:
            feed.wake()

    def signed_out(self) -> None:
        """A sign-in ended in this worker (committed): its streams end; from any thread."""
        if self.sign_ins is not None:
            self.sign_ins.signed_out()
        with self._lock:
            loop = self._loop if self._feeds else None
        if loop is not None:
            with contextlib.suppress(RuntimeError):  # its loop has closed (a test client's)
                loop.call_soon_threadsafe(self.wake)

    def leave(self, feed: Feed) -> None:
        with self._lock:
            feed.listeners -= 1
            if feed.listeners == 0 and self._feeds.get(feed.session_id) is feed:
                del self._feeds[feed.session_id]

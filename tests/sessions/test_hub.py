"""The hub's feeds take this worker's commits as they are handed over, and read the log only
when what comes does not follow on; the streams' sign-in re-checks are asked together."""

from __future__ import annotations

import asyncio
from concurrent.futures import ThreadPoolExecutor

from app.sessions.hub import Hub, Sent, SignIns


def in_own_loop(coroutine):
    """Run on a thread of its own: a browser test's loop may be running on this one."""
    with ThreadPoolExecutor(1) as thread:
        return thread.submit(asyncio.run, coroutine).result()


def entry(seq: int) -> Sent:
    return Sent(seq, "exercise_counted", f'{{"seq": {seq}}}')


def test_a_feed_takes_handed_entries_that_follow_on_and_reads_the_log_otherwise():
    reads: list[int] = []

    async def read(session_id: int, after: int) -> list[dict]:
        reads.append(after)
        return [{"seq": s, "type": "exercise_counted"} for s in range(after + 1, 6)]

    async def latest(ids: list[int]) -> dict[int, int]:
        return {}

    async def run() -> None:
        hub = Hub(poll_seconds=60)
        feed = hub.join(1, 2, read, latest)
        assert hub.watched(1) and not hub.watched(2)
        hub.publish(1, [entry(3)])  # follows on from 2: no read
        await asyncio.sleep(0)
        assert (feed.seq, reads) == (3, [])
        hub.publish(1, [entry(3)])  # already held: nothing to do
        await asyncio.sleep(0)
        assert (feed.seq, reads) == (3, [])
        hub.publish(1, [entry(5)])  # 4 is missing: the feed reads the log from 3
        for _ in range(3):
            await asyncio.sleep(0)
        assert (feed.seq, reads) == (5, [3])
        assert [s.seq for s in feed.after(2)] == [3, 4, 5]
        hub.notify(1, 5)  # a NOTIFY of what the feed holds: no read
        await asyncio.sleep(0)
        assert reads == [3]
        hub.leave(feed)
        assert not hub.watched(1)

    in_own_loop(run())


def test_sign_in_checks_waiting_together_are_one_query():
    asked: list[list[str]] = []

    async def check(hashes: list[str]) -> set[str]:
        asked.append(hashes)
        await asyncio.sleep(0)
        return {"a"}

    async def run() -> list[bool]:
        sign_ins = SignIns(check)
        return await asyncio.gather(*(sign_ins.still(h) for h in ["a", "b", "a"]))

    assert in_own_loop(run()) == [True, False, True]
    assert asked == [["a", "b"]]

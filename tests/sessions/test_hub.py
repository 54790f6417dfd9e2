"""The hub's feeds take this worker's commits as they are handed over, and read the log only
when what comes does not follow on; the streams' sign-in re-checks are asked together, once a
period for all open streams, and at once after a sign-out in this worker."""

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
        assert not hub.behind(1, 5) and hub.behind(1, 6) and not hub.behind(2, 1)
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
        sign_ins = SignIns(check, wake=lambda: None)
        return await asyncio.gather(*(sign_ins.still(h) for h in ["a", "b", "a"]))

    assert in_own_loop(run()) == [True, False, True]
    assert asked == [["a", "b"]]


def test_a_fresh_sign_in_is_delivered_on_without_a_query_until_a_sign_out_here():
    asked: list[list[str]] = []
    signed_in = {"a"}

    async def check(hashes: list[str]) -> set[str]:
        asked.append(hashes)
        return signed_in & set(hashes)

    async def run() -> list[bool]:
        sign_ins = SignIns(check, wake=lambda: None, seconds=60)  # no periodic check in here
        sign_ins.open("a")
        answers = [await sign_ins.still("a"), await sign_ins.still("a")]  # one query
        signed_in.clear()  # the token's row is deleted, and that commit says so:
        sign_ins.signed_out()
        answers += [await sign_ins.still("a"), sign_ins.fresh("a")]
        sign_ins.close("a")
        return answers

    assert in_own_loop(run()) == [True, True, False, False]
    assert asked == [["a"], ["a"]]


def test_a_sign_in_ended_elsewhere_wakes_its_idle_streams_after_one_query_for_all():
    asked: list[list[str]] = []
    signed_in = {"a", "b"}

    async def check(hashes: list[str]) -> set[str]:
        asked.append(hashes)
        return signed_in & set(hashes)

    async def run() -> tuple[bool, bool, bool]:
        woken = asyncio.Event()
        sign_ins = SignIns(check, wake=woken.set, seconds=0.01)
        for token_hash in ("a", "a", "b"):  # three streams, two sign-ins
            sign_ins.open(token_hash)
        assert await sign_ins.still("a") and await sign_ins.still("b")
        signed_in.discard("b")  # another worker's sign-out, or an expiry: nothing tells us
        await asyncio.wait_for(woken.wait(), 10)
        answers = sign_ins.fresh("b"), await sign_ins.still("b"), await sign_ins.still("a")
        for token_hash in ("a", "a", "b"):
            sign_ins.close(token_hash)
        return answers

    assert in_own_loop(run()) == (False, False, True)
    # The periodic check asks after both sign-ins at once, however many streams each has.
    assert ["a", "b"] in asked

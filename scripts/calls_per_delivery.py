"""Python calls per delivered stream event, server side: cProfile around the ASGI app, in-process.

Opens L dashboard streams on one session, then posts N single-event exercise batches, each
followed by its delivery to every stream, with worker-thread hops run inline (as
scripts/calls_per_post.py). The calls of the run with 1 stream, minus those with none, are
what the first stream adds to an event; the calls with L streams, minus those with 1, over
N x (L - 1), are what each further listener costs. Deterministic, unlike times here.
Usage: python scripts/calls_per_delivery.py [N] [L]
"""

from __future__ import annotations

import asyncio
import cProfile
import pstats
import sys
import tempfile

from calls_per_post import _post, _set_up, app_in, event_body, threads_inline
from fastapi.testclient import TestClient


class Listener:
    """One dashboard stream through the ASGI app: counts the events it is sent."""

    def __init__(self, app, path: str, token: str) -> None:
        self.sent = 0  # body chunks: one an entry (no ping comes in a run this short)
        self._gone = asyncio.Event()
        scope = {
            "type": "http",
            "asgi": {"version": "3.0"},
            "http_version": "1.1",
            "method": "GET",
            "scheme": "http",
            "path": path,
            "raw_path": path.encode(),
            "query_string": b"",
            "root_path": "",
            "headers": [(b"host", b"testserver"), (b"authorization", f"Bearer {token}".encode())],
            "client": ("127.0.0.1", 1),
            "server": ("testserver", 80),
            "state": {},
        }
        self.task = asyncio.ensure_future(app(scope, self._receive, self._send))

    async def _receive(self) -> dict:
        await self._gone.wait()
        return {"type": "http.disconnect"}

    async def _send(self, message: dict) -> None:
        # As little as can be: this runs inside the profile too.
        self.sent += message["type"] == "http.response.body"

    async def close(self) -> None:
        self._gone.set()
        await self.task


async def _settle(feed, before: int, listeners: list[Listener], base: list[int]) -> None:
    """Until the post's entries are in the feed and every stream has been sent them."""
    # The hub adds a commit's entries on the loop's next turn (call_soon_threadsafe), so the
    # feed may not hold them yet when the post has answered: the streams, caught up with
    # what it held, would pass for delivered.
    for _ in range(10_000):
        if feed.seq > before and all(
            li.sent - b == feed.seq for li, b in zip(listeners, base, strict=True)
        ):
            return
        await asyncio.sleep(0)
    raise AssertionError(f"not delivered: {feed.seq} {[li.sent for li in listeners]}")


def calls(posts: int, streams: int) -> int:
    """Python calls to post ``posts`` events and deliver each to ``streams`` streams."""
    with tempfile.TemporaryDirectory() as tmp:
        app = app_in(tmp)
        with TestClient(app) as client:
            created = _set_up(client, app)
            token = client.post(
                "/api/auth/token", data={"username": "alice", "password": "correct-horse-battery"}
            ).json()["access_token"]
        post_path = f"/api/sessions/{created['id']}/exercise-events"
        stream_path = f"/api/sessions/{created['id']}/stream"
        body = event_body
        threads_inline()

        async def run() -> int:
            listeners = [Listener(app, stream_path, token) for _ in range(streams)]
            # The log so far (created, started, the warm-up's entries), then one post to warm up.
            assert await _post(app, post_path, created["scale_token"], body(-1)) == 200
            await asyncio.sleep(0.2)
            feed = app.state.hub._feeds.get(created["id"])
            # Chunks so far, less the entries they carried: the start's headers, one a chunk.
            base = [listener.sent - feed.seq for listener in listeners]
            start = feed.seq if feed else 0
            profile = cProfile.Profile()
            profile.enable()
            for i in range(posts):
                before = feed.seq if feed else 0
                assert await _post(app, post_path, created["scale_token"], body(i)) == 200
                if feed is not None:
                    await _settle(feed, before, listeners, base)
            profile.disable()
            for listener in listeners:
                await listener.close()
            # Each post's exercise reached every stream: what the calls are the cost of.
            assert feed is None or feed.seq - start >= posts
            return pstats.Stats(profile).total_calls  # type: ignore[attr-defined]

        return asyncio.run(run())


def main(posts: int, streams: int) -> None:
    none, one, many = calls(posts, 0), calls(posts, 1), calls(posts, streams)
    print(f"{posts} posts: {none / posts:.0f} Python calls a post with no stream open")
    print(f"the first stream adds {(one - none) / posts:.0f} calls an event")
    print(f"each further listener: {(many - one) / (posts * (streams - 1)):.0f} calls a delivery")


if __name__ == "__main__":
    main(
        int(sys.argv[1]) if len(sys.argv) > 1 else 200,
        int(sys.argv[2]) if len(sys.argv) > 2 else 10,
    )

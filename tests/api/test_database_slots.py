"""Past its limit the server sheds load: a request finding the database's queue full is
answered 503 at once, not after queueing (issue 11)."""

from __future__ import annotations

import asyncio

import pytest

from app.api.unit_of_work import WAITING_PER_SLOT, DatabaseSlots
from app.db import DatabaseBusy


def test_a_request_past_a_full_queue_is_refused_at_once_and_the_queued_ones_get_slots():
    async def scenario() -> list[str]:
        slots = DatabaseSlots(1, wait_seconds=60)  # a refusal after the wait would hang here
        done: list[str] = []
        release = asyncio.Event()

        async def request(name: str) -> None:
            async with slots.slot():
                done.append(name)
                await release.wait()

        async def settle() -> None:
            for _ in range(20):  # the tasks run up to where they wait
                await asyncio.sleep(0)

        holder = asyncio.create_task(request("holder"))
        await settle()
        queued = [asyncio.create_task(request(f"queued {n}")) for n in range(WAITING_PER_SLOT)]
        await settle()
        with pytest.raises(DatabaseBusy, match="requests are waiting"):
            async with slots.slot():
                pass
        release.set()
        await asyncio.gather(holder, *queued)
        return done

    queued = [f"queued {n}" for n in range(WAITING_PER_SLOT)]
    assert asyncio.run(scenario()) == ["holder", *queued]

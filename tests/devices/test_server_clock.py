"""The server's clock: the midpoint of the shortest round trip, carried on by monotonic time."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import httpx
import pytest

from app.devices.common.server_clock import ClockUnknown, ServerClock

MS = timedelta(milliseconds=1)
SERVER = datetime(2026, 5, 4, 10, 0, 0, 250000, tzinfo=UTC)


class Machine:
    """A device's clocks: monotonic seconds and a wall clock 10 minutes ahead of the server."""

    def __init__(self) -> None:
        self.t = 100.0

    def monotonic(self) -> float:
        return self.t

    def wall(self) -> datetime:
        return SERVER + timedelta(minutes=10, seconds=self.t - 100.0)


def serving(machine: Machine, trips: list[float], *, time_endpoint: bool = True):
    """A server answering after each round trip in ``trips`` (half each way)."""
    trips = list(trips)

    def handle(request: httpx.Request) -> httpx.Response:
        trip = trips.pop(0)
        machine.t += trip / 2
        now = SERVER + timedelta(seconds=machine.t - 100.0)
        machine.t += trip / 2
        date = now.strftime("%a, %d %b %Y %H:%M:%S GMT")
        if not time_endpoint:
            return httpx.Response(404, headers={"date": date}, json={"detail": "Not Found"})
        return httpx.Response(200, headers={"date": date}, json={"now": now.isoformat()})

    return httpx.Client(base_url="http://clinic", transport=httpx.MockTransport(handle))


def test_the_shortest_round_trip_wins_and_the_wall_clock_is_ignored():
    machine = Machine()
    clock = ServerClock(monotonic=machine.monotonic, wall=machine.wall)
    assert clock.now() is None and not clock.synced
    sample = clock.sync(serving(machine, [0.8, 0.02, 0.4]))
    assert sample.round_trip == pytest.approx(0.02)
    machine.t += 30
    assert clock.now() == pytest.approx(SERVER + timedelta(seconds=machine.t - 100.0), abs=MS)
    assert clock.describe()["offset_seconds"] == pytest.approx(-600, abs=0.01)
    # A time the device stamped itself, in the server's time.
    assert clock.from_wall(machine.wall()) == pytest.approx(clock.now(), abs=MS * 10)


def test_without_the_time_endpoint_the_date_header_gives_it_to_the_second():
    machine = Machine()
    clock = ServerClock(monotonic=machine.monotonic, wall=machine.wall)
    clock.sync(serving(machine, [0.01] * 3, time_endpoint=False))
    error = abs((clock.now() - (SERVER + timedelta(seconds=machine.t - 100.0))).total_seconds())
    assert error <= 0.5
    assert clock.describe()["uncertainty_seconds"] >= 0.5


def test_an_unreachable_server_leaves_the_clock_unknown():
    def refuse(request: httpx.Request) -> httpx.Response:
        raise httpx.ConnectError("refused")

    clock = ServerClock()
    client = httpx.Client(base_url="http://clinic", transport=httpx.MockTransport(refuse))
    with pytest.raises(ClockUnknown, match="refused"):
        clock.sync(client)
    assert clock.now() is None

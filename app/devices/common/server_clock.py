"""The server's clock as a device sees it: events are stamped in server time, not the device's.

A computer beside the scale may be minutes off (no NTP on the clinic network, a dead CMOS
battery). The server refuses events it thinks are in the future and those before the start,
so a device must not trust its own wall clock. ``sync()`` asks ``GET /api/time`` (falling back
to the ``Date`` header, to the second, for a server without it) a few times and keeps the
sample with the shortest round trip, taking the server's time to be at its midpoint (the NTP
rule: the error is at most half the round trip). From then on ``now()`` is that server time
plus the *monotonic* seconds since, so neither a skewed nor a jumping wall clock matters;
``wall_offset`` (server minus the device's wall clock) converts times stamped before the
first sync.
"""

from __future__ import annotations

import email.utils
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import httpx

from app.devices.common.server_reach import ReachLog


class ClockUnknown(Exception):
    """The server's time could not be learned (unreachable, or no usable answer)."""


@dataclass(frozen=True)
class ClockSample:
    """One measurement: the server's time at the device's monotonic ``at``."""

    server: datetime
    at: float
    round_trip: float
    wall_offset: float


def _server_time(response: httpx.Response) -> tuple[datetime, float]:
    """The server time an answer gives, and how coarse it is (seconds)."""
    if response.status_code == 200:
        try:
            now = datetime.fromisoformat(response.json()["now"])
            if now.tzinfo is not None:
                return now, 0.0
        except (ValueError, KeyError, TypeError):
            pass
    date = response.headers.get("date")
    if date:
        try:
            # Date is truncated to the second: its middle is half a second later.
            return email.utils.parsedate_to_datetime(date) + timedelta(seconds=0.5), 0.5
        except (TypeError, ValueError):
            pass
    raise ClockUnknown(f"the server's answer (HTTP {response.status_code}) gives no time")


class ServerClock:
    """The server's time now, from the last sync and the monotonic clock."""

    def __init__(
        self,
        *,
        monotonic: Callable[[], float] = time.monotonic,
        wall: Callable[[], datetime] = lambda: datetime.now(UTC),
        samples: int = 3,
    ) -> None:
        self.monotonic = monotonic
        self.wall = wall
        self.samples = samples
        self.sample: ClockSample | None = None

    @property
    def synced(self) -> bool:
        return self.sample is not None

    def sync(self, client: httpx.Client) -> ClockSample:
        """Measure the server's clock; ClockUnknown if it cannot be reached or gives no time."""
        best: ClockSample | None = None
        error = "no answer"
        for _ in range(self.samples):
            wall_before, sent = self.wall(), self.monotonic()
            try:
                response = client.get("/api/time")
            except httpx.TransportError as exc:
                error = f"{type(exc).__name__}: {exc}"
                continue
            received, wall_after = self.monotonic(), self.wall()
            server, coarse = _server_time(response)
            round_trip = received - sent
            midpoint = sent + round_trip / 2
            wall_mid = wall_before + (wall_after - wall_before) / 2
            sample = ClockSample(
                server=server,
                at=midpoint,
                round_trip=round_trip + 2 * coarse,
                wall_offset=(server - wall_mid).total_seconds(),
            )
            if best is None or sample.round_trip < best.round_trip:
                best = sample
        if best is None:
            raise ClockUnknown(f"cannot read the server's clock: {error}")
        self.sample = best
        return best

    def now(self) -> datetime | None:
        """The server's time now; None before the first sync."""
        if self.sample is None:
            return None
        return self.sample.server + timedelta(seconds=self.monotonic() - self.sample.at)

    def from_wall(self, stamped: datetime) -> datetime | None:
        """A time stamped by the device's wall clock, in server time; None before a sync."""
        if self.sample is None:
            return None
        return stamped + timedelta(seconds=self.sample.wall_offset)

    def describe(self) -> dict[str, float | None]:
        """For the bridge's health: how far the device's clock is off, and how sure we are."""
        if self.sample is None:
            return {"offset_seconds": None, "uncertainty_seconds": None}
        return {
            "offset_seconds": round(self.sample.wall_offset, 3),
            "uncertainty_seconds": round(self.sample.round_trip / 2, 3),
        }


@dataclass(eq=False)
class ClockSyncs:
    """A bridge's syncs of the server's clock: when the next is due, and what its log says."""

    reach: ReachLog
    monotonic: Callable[[], float]
    log: logging.Logger
    stamped: str  # what the bridge stamps in the server's time: "frames", "events"
    learned: Callable[[ServerClock], None]  # after each sync that measured the clock
    due_at: float | None = None

    def when_due(
        self,
        clock: ServerClock,
        client: httpx.Client,
        *,
        every_seconds: float,
        retry_seconds: float,
    ) -> bool:
        """Measure the server's clock when due; False while it has never been learned."""
        if self.due_at is not None and self.monotonic() < self.due_at:
            return True
        first = not clock.synced
        try:
            sample = clock.sync(client)
        except ClockUnknown as exc:
            if first:
                self.reach.failed(str(exc))
                return False
            # The last measurement holds (monotonic time drifts by parts per million).
            self.log.debug("the server's clock stays as last measured: %s", exc)
            self.due_at = self.monotonic() + retry_seconds
            return True
        self.due_at = self.monotonic() + every_seconds
        self.reach.answered()
        if first or abs(sample.wall_offset) > 1:
            self.log.info(
                "server clock learned: this computer's clock is %+.3f s off the server's "
                "(± %.3f s); %s are stamped in the server's time",
                -sample.wall_offset,
                sample.round_trip / 2,
                self.stamped,
            )
        self.learned(clock)
        return True

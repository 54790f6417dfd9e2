"""Session time shared by the simulated patient and the bridge, at ``--speed`` times the wall's."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from datetime import datetime, timedelta


class SessionClock:
    """Session time shared by the simulated patient and the bridge, mapped to the session's clock.

    Running (speed K > 0): seconds = base + (monotonic - t0) * K, never past ``limit``, which
    the patient sets just before the window's end. Stepped (speed 0): it moves only when the
    patient moves it. ``now()`` is the session's clock time: ``origin`` + session seconds.
    """

    def __init__(
        self,
        origin: datetime,
        seconds: float,
        speed: float,
        *,
        monotonic: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if speed < 0 or not math.isfinite(speed):
            raise ValueError(f"speed {speed} must be 0 (stepped) or positive")
        self.origin = origin
        self.speed = speed
        self._monotonic = monotonic
        self._sleep = sleep
        self._lock = threading.Lock()
        self._base = seconds
        self._t0 = monotonic()
        self._limit = math.inf
        self._held = False

    @property
    def stepped(self) -> bool:
        return self.speed == 0

    def _seconds(self) -> float:
        if self.stepped or self._held:
            return self._base
        return min(self._base + (self._monotonic() - self._t0) * self.speed, self._limit)

    def seconds(self) -> float:
        """Session seconds now."""
        with self._lock:
            return self._seconds()

    def at(self, seconds: float) -> datetime:
        """The session's clock time at ``seconds`` of session time."""
        return self.origin + timedelta(seconds=seconds)

    def now(self) -> datetime:
        """The session's clock time now: what the bridge stamps its events with."""
        return self.at(self.seconds())

    def run(self, start: float, until: float) -> None:
        """Go on from ``start`` (a window's start) and wait at ``until`` (just before its end)."""
        with self._lock:
            self._base, self._t0, self._limit = start, self._monotonic(), until

    def hold(self) -> None:
        """Stop session time where it is (the session is paused)."""
        with self._lock:
            self._base, self._held = self._seconds(), True

    def release(self) -> None:
        """Let session time run again from where it was held."""
        with self._lock:
            self._t0, self._held = self._monotonic(), False

    def advance(self, seconds: float, *, budget: float = math.inf) -> bool:
        """Let session time reach ``seconds`` (at most the limit); False if ``budget`` wall
        seconds passed first. Running, it sleeps; stepped, it jumps."""
        with self._lock:
            target = min(seconds, self._limit)
            if self.stepped:
                self._base = max(self._base, target)
                return True
        deadline = self._monotonic() + budget
        while True:
            now = self.seconds()
            if now >= target:
                return True
            left = deadline - self._monotonic()
            if left <= 0:
                return False
            self._sleep(max(min((target - now) / self.speed, left, 0.05), 0.0002))

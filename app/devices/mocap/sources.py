"""Where a bridge's frames come from, each frame stamped in the server's time.

``read(clock)`` gives the frames captured since the last call, as (server time, frame), or
None once the source has ended. A source turns its own clock into the server's: a replay
maps its first frame to the server's time when it starts and plays on at ``speed``; a Lab
Streaming Layer stream's times are on the LSL clock of this computer, which ``pylsl``
corrects for the sender's (proc_clocksync), and lie that many seconds before the server's now.
"""

from __future__ import annotations

import math
import queue
import time
from collections.abc import Callable
from datetime import datetime, timedelta
from typing import Any, Protocol

from app.devices.common.server_clock import ServerClock
from app.devices.mocap.frames import Frame

Stamped = tuple[datetime, Frame]
CHANNELS = ("human x", "human y", "human heading", "robot x", "robot y", "robot heading")


class SourceError(Exception):
    """A source that cannot be opened or read; the message says why."""


class FrameSource(Protocol):
    """What the bridge reads frames from."""

    kind: str
    name: str

    def read(self, clock: ServerClock) -> list[Stamped] | None: ...

    def close(self) -> None: ...


class ReplaySource:
    """Recorded frames played as if captured now: the first at the server's time when the
    replay starts, the rest as far after it as they were recorded, paced at ``speed``
    (0: as fast as they can be posted; stamps keep the recorded spacing either way)."""

    kind = "replay"

    def __init__(
        self,
        frames: list[Frame],
        *,
        name: str,
        speed: float = 1.0,
        monotonic: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if speed < 0 or not math.isfinite(speed):
            raise ValueError(f"speed {speed} must be 0 (as fast as it goes) or positive")
        self.frames, self.name, self.speed = frames, name, speed
        self._monotonic, self._sleep = monotonic, sleep
        self._next = 0
        self._anchor: tuple[datetime, float] | None = None  # (server time, monotonic) of frame 0

    def read(self, clock: ServerClock) -> list[Stamped] | None:
        if self._next >= len(self.frames):
            return None
        if self._anchor is None:
            now = clock.now()
            if now is None:
                raise SourceError("the server's clock is not known yet")
            self._anchor = (now, self._monotonic())
        server, began = self._anchor
        t0 = self.frames[0].t
        if self.speed == 0:
            upto = len(self.frames)
        else:
            reached = t0 + (self._monotonic() - began) * self.speed
            upto = self._next
            while upto < len(self.frames) and self.frames[upto].t <= reached:
                upto += 1
            if upto == self._next:
                wait = (self.frames[upto].t - reached) / self.speed
                self._sleep(min(max(wait, 0.0), 0.05))
                return []
        chosen, self._next = self.frames[self._next : upto], upto
        return [(server + timedelta(seconds=f.t - t0), f) for f in chosen]

    def close(self) -> None:
        pass


class QueueSource:
    """Frames put in by another thread already stamped (a simulation in session time)."""

    kind = "simulation"

    def __init__(self, name: str = "simulated participant") -> None:
        self.name = name
        self._queue: queue.Queue[list[Stamped] | None] = queue.Queue()

    def put(self, frames: list[Stamped]) -> None:
        self._queue.put(frames)

    def end(self) -> None:
        self._queue.put(None)

    def read(self, clock: ServerClock) -> list[Stamped] | None:
        try:
            return self._queue.get(timeout=0.05)
        except queue.Empty:
            return []

    def close(self) -> None:
        pass


def load_pylsl() -> Any:
    """pylsl, the optional extra: ``pip install 'attune[mocap]'``; SourceError without it."""
    try:
        import pylsl
    except ImportError:
        raise SourceError("--lsl-stream needs pylsl: pip install 'attune[mocap]'") from None
    except (OSError, RuntimeError) as exc:  # pylsl is there but liblsl cannot load
        raise SourceError(f"pylsl cannot load liblsl: {exc}") from None
    return pylsl


class LslSource:
    """A Lab Streaming Layer stream of 6 channels, in this order: the person's x, y (mm) and
    heading (radians), then the robot's."""

    kind = "lsl"

    def __init__(self, name: str, *, timeout: float = 10.0, pylsl: Any = None) -> None:
        lsl = pylsl or load_pylsl()
        self.name = name
        found = lsl.resolve_byprop("name", name, 1, timeout)
        if not found:
            raise SourceError(f"no LSL stream named {name!r} found within {timeout:g} s")
        info = found[0]
        if info.channel_count() != len(CHANNELS):
            raise SourceError(
                f"LSL stream {name!r} has {info.channel_count()} channels; a pose stream has "
                f"{len(CHANNELS)}: {', '.join(CHANNELS)}"
            )
        self.local_clock = lsl.local_clock
        # Times on this computer's LSL clock whatever the sender's; kept 6 min while unread.
        self.inlet = lsl.StreamInlet(info, max_buflen=360, processing_flags=lsl.proc_clocksync)

    def read(self, clock: ServerClock) -> list[Stamped] | None:
        try:
            samples, stamps = self.inlet.pull_chunk(timeout=0.05, max_samples=1024)
        except RuntimeError as exc:  # pylsl's LostError and the rest: the source has failed
            raise SourceError(f"LSL stream {self.name!r}: {exc}") from None
        if not stamps:
            return []
        now, local = clock.now(), self.local_clock()
        if now is None:
            raise SourceError("the server's clock is not known yet")
        frames = []
        for values, stamp in zip(samples, stamps, strict=True):
            v = [float(x) for x in values]
            frame = Frame(float(stamp), (v[0], v[1], v[2]), (v[3], v[4], v[5]))
            frames.append((now - timedelta(seconds=local - frame.t), frame))
        return frames

    def close(self) -> None:
        self.inlet.close_stream()

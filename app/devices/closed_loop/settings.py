"""How the closed loop runs, and the error that stops it."""

from __future__ import annotations

import math
from dataclasses import dataclass

from app.devices.scale.bridge_settings import BridgeSettings
from app.devices.scale.counter import CounterSettings

SETTLE_SECONDS = 1.5
"""A real balance's settling time after a pencil falls in, in session seconds."""
STEPPED_SPEED = 1000.0
"""At speed 0 the pan and the bridge run this many times faster than real time."""
MIN_WALL_SECONDS = 0.001


class ClosedLoopError(Exception):
    """The closed loop cannot run or go on; the message says why."""


@dataclass(frozen=True)
class LoopSettings:
    """How the closed loop runs; the balance's and bridge's times are in session seconds."""

    speed: float = 60.0
    max_pencils: int = CounterSettings.max_pencils_per_step
    settle_seconds: float = SETTLE_SECONDS
    hold_seconds: float = CounterSettings.hold_seconds
    poll_seconds: float = BridgeSettings.poll_seconds
    stable_readings: int = CounterSettings.stable_readings
    noise_sd: float = 0.02
    noise_seed: int | None = None
    look_every: float = 0.2
    """Wall seconds between the patient's looks at the robot within a window (running only)."""
    delivery_timeout: float = 30.0
    """Wall seconds to wait at a window's end for the bridge to deliver the bin's pencils."""

    def __post_init__(self) -> None:
        if self.speed < 0 or not math.isfinite(self.speed):
            raise ValueError(f"speed {self.speed} must be 0 (as fast as it goes) or positive")
        CounterSettings(max_pencils_per_step=self.max_pencils)  # the one rule for the limit

    @property
    def physics_speed(self) -> float:
        """How many times faster than real time the pan and the bridge run."""
        return self.speed or STEPPED_SPEED

    def wall(self, session_seconds: float) -> float:
        return max(session_seconds / self.physics_speed, MIN_WALL_SECONDS)

    @property
    def counting_seconds(self) -> float:
        """Session time the pan takes to settle and the bridge to count what fell in."""
        return self.settle_seconds + self.hold_seconds

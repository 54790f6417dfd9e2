"""The mocap bridge's settings, apart from the bridge: its command's defaults import little."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BridgeSettings:
    """How the bridge batches, retries and complains; the defaults suit a 60 Hz capture."""

    batch_seconds: float = 0.5  # capture time in one batch
    flush_seconds: float = 0.5  # a partial batch is sent once its first frame is this old
    max_frames: int = 600  # at most this many frames a batch (10 s at 60 Hz, ~120 KB)
    retry_seconds: float = 1.0
    max_retry_seconds: float = 30.0
    silent_seconds: float = 2.0  # math.inf: a source that pauses by design (a simulation)
    health_every_seconds: float = 5.0
    held_report_seconds: float = 10.0
    clock_sync_seconds: float = 300.0

"""The scale bridge's settings, apart from the bridge: its command's defaults import little."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BridgeSettings:
    """How often the bridge asks, retries and complains; defaults suit the real balance."""

    poll_seconds: float = 0.5
    batch_size: int = 50
    retry_seconds: float = 1.0
    max_retry_seconds: float = 30.0
    reopen_seconds: float = 2.0
    silent_seconds: float = 5.0
    unstable_seconds: float = 30.0
    health_every_seconds: float = 5.0
    clock_sync_seconds: float = 300.0
    held_report_seconds: float = 10.0

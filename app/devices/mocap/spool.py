"""The motion-capture bridge's spool: its pose batches until the server has answered for each.

A device spool (app/devices/common/spool.py); each event is one batch, ``{"id",
"occurred_at", "samples"}``: its id is the batch_id the server keeps it under, its time the
first frame's, its samples as POST /pose-samples takes them (in the server's time).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from app.devices.common.spool import EventSpool


class MocapSpool(EventSpool):
    """The pending pose batches of one session's motion-capture bridge, oldest first."""

    device = "mocap"

    def add(  # type: ignore[override]
        self, *, occurred_at: datetime, samples: list[dict[str, Any]]
    ) -> dict:
        """Spool a batch under a new key; returns it as it will be posted."""
        return super().add(occurred_at=occurred_at, samples=samples)

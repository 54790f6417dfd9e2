"""The scale bridge's spool: its exercise events, and the bin's baseline and pencil weight.

The file is a device spool (app/devices/common/spool.py); each event is ``{"id",
"occurred_at", "count", "weight_grams"}`` and the state line carries ``baseline_grams`` (the
last settled weight, also each event's ``weight_grams``, so a restarted bridge counts pencils
moved while it was down) and ``pencil_grams`` (the calibration).
"""

from __future__ import annotations

import os
from datetime import datetime
from typing import Any

from app.devices.common.spool import EventSpool


class ScaleSpool(EventSpool):
    """The pending exercise events of one session's scale bridge, in the order they were counted."""

    device = "scale"

    def __init__(self, path: str | os.PathLike[str], **options: Any) -> None:
        """``options`` as EventSpool's: ``session_id`` and, for tests, ``now``."""
        self.baseline_grams: float | None = None
        self.pencil_grams: float | None = None
        super().__init__(path, **options)

    def _notes(self) -> dict[str, Any]:
        return {"baseline_grams": self.baseline_grams, "pencil_grams": self.pencil_grams}

    def _noted(self, state: dict[str, Any]) -> None:
        if "baseline_grams" in state:
            self.baseline_grams = state["baseline_grams"]
        if state.get("pencil_grams") is not None:
            self.pencil_grams = state["pencil_grams"]

    def _spooled(self, event: dict[str, Any]) -> None:
        if event.get("weight_grams") is not None:
            self.baseline_grams = event["weight_grams"]

    def add(  # type: ignore[override]
        self,
        *,
        occurred_at: datetime,
        count: int,
        weight_grams: float | None,
        clock: str = "server",
    ) -> dict:
        """Spool a counted exercise under a new key; returns the event as it will be posted."""
        grams = None if weight_grams is None else round(weight_grams, 2)
        return super().add(occurred_at=occurred_at, clock=clock, count=count, weight_grams=grams)

    def note(  # type: ignore[override]
        self, *, baseline_grams: float | None = None, pencil_grams: float | None = None
    ) -> None:
        """Write down a new baseline or pencil weight, for a restarted bridge."""
        with self._lock:
            if baseline_grams is not None:
                self.baseline_grams = round(baseline_grams, 2)
            if pencil_grams is not None:
                self.pencil_grams = pencil_grams
        super().note()

"""Telling the server what a bridge's spool holds, and letting go of what a clinician decided.

A held event (the server would not use it) stays in the spool, no longer posted, until the
server says a clinician accepted or discarded it. The bridge reports its held events every
``every_seconds``, and at once after a new one; the answer settles those decided.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from app.devices.common.poster import EventPoster
from app.devices.common.spool import EventSpool


class HeldReports:
    """A bridge's reports of its held events to the server's held path."""

    def __init__(
        self,
        spool: EventSpool,
        poster: EventPoster,
        *,
        clock: Callable[[], float],
        log: logging.Logger,
    ) -> None:
        self.spool = spool
        self.poster = poster
        self.clock = clock
        self.log = log
        self.reported_at: float | None = None

    def soon(self) -> None:
        """A new event is held: report at the next chance."""
        self.reported_at = None

    def report(self, body: Callable[[], list[dict[str, Any]]], *, every_seconds: float) -> None:
        """When due, send ``body()`` (the held events as the server takes them); settle answers."""
        last = self.reported_at
        if last is not None and self.clock() - last < every_seconds:
            return
        held = body()
        if not held:
            return
        self.reported_at = self.clock()
        self._settle(self.poster.post_held(held[:500]))

    def settle_decided(self) -> None:
        """Ask (read only) what became of the held events and let go of those decided: what a
        bridge does before it stops, also once its session has ended."""
        mine = {event["id"] for event, _ in self.spool.held()}
        if not mine:
            return
        answers = self.poster.held_decisions()  # the session's: another bridge's too
        self._settle(None if answers is None else {k: v for k, v in answers.items() if k in mine})

    def _settle(self, answers: dict[str, str] | None) -> None:
        if answers is None:
            return
        decided = [(key, status, None) for key, status in answers.items() if status != "held"]
        for key, status, _ in decided:
            self.log.info("held event %s was %s by a clinician", key, status)
        self.spool.settle(decided)

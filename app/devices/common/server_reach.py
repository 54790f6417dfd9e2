"""Whether a bridge's server answers: what its health and its log say of the connection."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

from app.devices.common.poster import Fatal
from app.devices.common.spool import EventSpool


@dataclass
class ServerReach:
    """Whether the server answers (None until it is first tried), since when not, and why."""

    reachable: bool | None = None
    unreachable_since: float | None = None
    last_error: str | None = None

    def answered(self) -> bool:
        """The server answered; True if it was unreachable until now."""
        was = self.reachable
        self.reachable, self.unreachable_since, self.last_error = True, None, None
        return was is False

    def failed(self, reason: str, clock: Callable[[], float]) -> bool:
        """The server did not answer; True if it was not known to be unreachable until now."""
        # The outage starts at its first failure: later ones keep that time.
        if self.unreachable_since is None:
            self.unreachable_since = clock()
        was = self.reachable
        self.reachable, self.last_error = False, reason
        return was is not False


@dataclass(eq=False)
class ReachLog:
    """A bridge's server reach as it logs it: once lost, once back, and a refusal that stops it."""

    reach: ServerReach  # part of the bridge's state for its health: changed under its lock
    lock: threading.Lock
    clock: Callable[[], float]
    log: logging.Logger
    spool: EventSpool
    unit: str  # what waits in the spool: "batch(es)", "event(s)"

    def answered(self) -> None:
        """The server answered: logged if it was unreachable until now."""
        with self.lock:
            again = self.reach.answered()
        if again:
            self.log.info("the server is reachable again")

    def failed(self, reason: str) -> None:
        """The server did not answer: logged if it was not known to be unreachable until now."""
        with self.lock:
            newly = self.reach.failed(reason, self.clock)
        if newly:
            self.log.warning(
                "cannot reach the server (%s); %d %s kept in the spool, retrying",
                reason,
                len(self.spool),
                self.unit,
            )

    def refused(self, fatal: Fatal, *, token: str) -> None:
        """The server refuses the bridge (``token``: whose token it is): why, and what stays."""
        hint = {
            401: f"the {token} token has expired or is missing (a finished session's token is)",
            403: f"this is not the session's {token} token",
            404: "no such session on this server (or the --server URL is wrong)",
        }.get(fatal.status, "the server refuses the bridge")
        self.log.error(
            "the server refused the bridge (HTTP %d: %s): %s. Stopping; %d %s stay in %s",
            fatal.status,
            fatal.reason,
            hint,
            len(self.spool),
            self.unit,
            self.spool.path,
        )

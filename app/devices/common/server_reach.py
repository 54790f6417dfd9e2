"""Whether a bridge's server answers: what its health and its log say of the connection."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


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

"""Sign-in throttling: failed sign-ins are counted per account and per client, then refused."""

from __future__ import annotations

from datetime import UTC, datetime

from limits import RateLimitItem, parse
from limits.storage import MemoryStorage
from limits.strategies import MovingWindowRateLimiter

from app.errors import DomainError

# ASVS 5.0 V6.3.1: a few guesses per account, more per client (a clinic shares one address).
PER_ACCOUNT = parse("5/15 minutes")
PER_CLIENT = parse("20/15 minutes")


class TooManySignIns(DomainError):
    """Sign-ins are locked out for a while; the message says until when."""

    status = 429

    def __init__(self, message: str, retry_after: int) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class SignInThrottle:
    """Failed sign-ins in a moving window, in this process's memory (one per server process)."""

    def __init__(self) -> None:
        self._limiter = MovingWindowRateLimiter(MemoryStorage())

    def _checks(self, username: str, client: str) -> list[tuple[RateLimitItem, str, str]]:
        return [
            (PER_ACCOUNT, "account", username.lower()),
            (PER_CLIENT, "client", client),
        ]

    def check(self, *, username: str, client: str) -> None:
        """Refuse, before any password is hashed, a sign-in whose account or client is locked."""
        for item, scope, key in self._checks(username, client):
            if self._limiter.test(item, scope, key):
                continue
            reset = self._limiter.get_window_stats(item, scope, key).reset_time
            until = datetime.fromtimestamp(reset, UTC)
            who = "this account" if scope == "account" else "this computer"
            raise TooManySignIns(
                f"too many failed sign-ins for {who}: sign-in is locked until "
                f"{until:%H:%M:%S} UTC ({until.isoformat(timespec='seconds')}); "
                "an admin can help if you have forgotten the password",
                retry_after=max(1, int(reset - datetime.now(UTC).timestamp()) + 1),
            )

    def failed(self, *, username: str, client: str) -> None:
        for item, scope, key in self._checks(username, client):
            self._limiter.hit(item, scope, key)

    def succeeded(self, *, username: str) -> None:
        """A right password clears the account's failures (not the client's)."""
        self._limiter.clear(PER_ACCOUNT, "account", username.lower())

"""Sign-in throttling: failed sign-ins counted per account and per client, in the database.

Kept in the database, not a process's memory, so every worker of ``attune serve --workers N``
counts the same failures (a guesser gains nothing by landing on another worker).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from app.accounts.models import SignInFailure
from app.errors import DomainError


@dataclass(frozen=True)
class Rule:
    scope: str
    limit: int
    window: timedelta


# ASVS 5.0 V6.3.1: a few guesses per account, more per client (a clinic shares one address).
PER_ACCOUNT = Rule("account", 5, timedelta(minutes=15))
PER_CLIENT = Rule("client", 20, timedelta(minutes=15))
WINDOW = max(PER_ACCOUNT.window, PER_CLIENT.window)


class TooManySignIns(DomainError):
    """Sign-ins are locked out for a while; the message says until when."""

    status = 429

    def __init__(self, message: str, retry_after: int) -> None:
        super().__init__(message)
        self.retry_after = retry_after


def _key(text: str) -> str:
    # Hashed: bounded, and any bytes a client sends (a NUL, 300 characters) can be stored.
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()


def _keys(username: str, client: str) -> list[tuple[Rule, str]]:
    return [(PER_ACCOUNT, _key(username.lower())), (PER_CLIENT, _key(client))]


def check(db: Session, *, username: str, client: str, now: datetime) -> None:
    """Refuse, before any password is hashed, a sign-in whose account or client is locked."""
    for rule, key in _keys(username, client):
        times = list(
            db.scalars(
                select(SignInFailure.at)
                .where(
                    SignInFailure.scope == rule.scope,
                    SignInFailure.key == key,
                    SignInFailure.at > now - rule.window,
                )
                .order_by(SignInFailure.at)
            )
        )
        if len(times) < rule.limit:
            continue
        # A moving window: it opens when enough of the failures in it have aged out.
        until = times[len(times) - rule.limit] + rule.window
        who = "this account" if rule.scope == "account" else "this computer"
        raise TooManySignIns(
            f"too many failed sign-ins for {who}: sign-in is locked until "
            f"{until:%H:%M:%S} UTC ({until.isoformat(timespec='seconds')}); "
            "an admin can help if you have forgotten the password",
            retry_after=max(1, int((until - now).total_seconds()) + 1),
        )


def failed(db: Session, *, username: str, client: str, now: datetime) -> None:
    """Count a failure against the account and the client; forget failures past the window."""
    db.execute(delete(SignInFailure).where(SignInFailure.at <= now - WINDOW))
    for rule, key in _keys(username, client):
        db.add(SignInFailure(scope=rule.scope, key=key, at=now))
    db.flush()


def succeeded(db: Session, *, username: str) -> None:
    """A right password clears the account's failures (not the client's)."""
    db.execute(
        delete(SignInFailure).where(
            SignInFailure.scope == PER_ACCOUNT.scope,
            SignInFailure.key == _key(username.lower()),
        )
    )

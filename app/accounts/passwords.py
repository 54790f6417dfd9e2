"""Argon2 password hashes at the cost the settings choose (ATTUNE_PASSWORD_HASH_COST)."""

from __future__ import annotations

import dataclasses
import functools
import os
import secrets
import threading
from typing import Literal

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from argon2.profiles import RFC_9106_LOW_MEMORY

HashCost = Literal["standard", "quick"]
# standard: RFC 9106's second recommended option (t=3, 64 MiB, p=4), argon2-cffi's default.
# quick: one pass over 1 MiB, for tests only; production mode refuses it.
PARAMETERS = {
    "standard": RFC_9106_LOW_MEMORY,
    "quick": dataclasses.replace(RFC_9106_LOW_MEMORY, time_cost=1, memory_cost=1024, parallelism=1),
}
# Argon2 is meant to be costly: a few at a time, so a sign-in flood leaves CPU for the rest.
_hashing = threading.BoundedSemaphore(max(1, (os.cpu_count() or 2) // 2))


def configured_cost() -> HashCost:
    """The cost the environment's settings choose, for callers that hold no settings."""
    from app.settings import Settings

    return Settings().password_hash_cost


@functools.cache
def hasher(cost: HashCost) -> PasswordHasher:
    return PasswordHasher.from_parameters(PARAMETERS[cost])


@functools.cache
def _dummy_hash(cost: HashCost) -> str:
    """What an unknown username's password is checked against, so it costs as much."""
    return hasher(cost).hash(secrets.token_urlsafe(16))


def hash_password(password: str, *, cost: HashCost | None = None) -> str:
    with _hashing:
        return hasher(cost or configured_cost()).hash(password)


def password_matches(password_hash: str | None, password: str, *, cost: HashCost | None) -> bool:
    """Whether ``password`` is the one hashed; None (no such account) costs a dummy check.

    A hash's own parameters decide how it is checked: a change of the setting keeps every
    stored password working.
    """
    cost = cost or configured_cost()
    with _hashing:
        try:
            return hasher(cost).verify(password_hash or _dummy_hash(cost), password) and bool(
                password_hash
            )
        except (VerificationError, InvalidHashError):
            return False

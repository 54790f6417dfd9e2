"""Domain errors: each carries its HTTP status; app/api/errors.py turns them into answers.

The standard library only: the engine's errors (app/adaptation/errors.py) belong to this
hierarchy too, and the engine imports nothing else.
"""

from __future__ import annotations


class DomainError(Exception):
    """An error with a meaning the client can act on; ``status`` is its HTTP code."""

    status = 400
    retry_after: int | None = None  # seconds, for an answer that says when to try again

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class NotFound(DomainError):
    status = 404


class Unauthorized(DomainError):
    status = 401


class Forbidden(DomainError):
    status = 403


class Conflict(DomainError):
    status = 409


class Invalid(DomainError, ValueError):
    """Input that cannot be used; a ValueError too, as callers outside the web expect."""

    status = 422

"""Domain errors: each carries its meaning; app/api/errors.py turns them into HTTP answers."""

from __future__ import annotations


class DomainError(Exception):
    """An error with a meaning the client can act on; ``status`` is its HTTP code."""

    status = 400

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


class Invalid(DomainError):
    status = 422

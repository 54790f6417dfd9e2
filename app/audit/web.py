"""What the routers use to record a request: its address, and a read's entry of its own."""

from __future__ import annotations

from typing import Any

from fastapi import Request

from app.audit.service import record_apart


def client_of(request: Request) -> str | None:
    """The address the request came from (the proxy's X-Forwarded-For when trusted)."""
    return request.client.host if request.client else None


def record_access(request: Request, **fields: Any) -> None:
    """Record a read, committed before the answer is sent.

    A GET's own transaction only reads (on SQLite it holds no write lock and may not take
    one later), so its entry is written in a short transaction of its own.
    """
    record_apart(request.app.state.sessionmaker, client=client_of(request), **fields)

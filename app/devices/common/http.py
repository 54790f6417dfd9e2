"""The HTTP client a device talks to the clinic server with, and the server's answers in words."""

from __future__ import annotations

import httpx


def device_client(
    server: str,
    token: str | None,
    *,
    timeout: float = 5.0,
    transport: httpx.BaseTransport | None = None,
) -> httpx.Client:
    """A client on ``server`` that sends the device's token; connecting gives up after 3 s."""
    return httpx.Client(
        base_url=server.rstrip("/"),
        headers={"Authorization": f"Bearer {token}"} if token else None,
        timeout=httpx.Timeout(timeout, connect=min(timeout, 3.0)),
        transport=transport,
    )


def detail(response: httpx.Response) -> str:
    """What the server said was wrong: its ``detail``, else the start of the body."""
    try:
        body = response.json()
    except ValueError:
        return response.text.strip()[:200] or response.reason_phrase
    if isinstance(body, dict) and "detail" in body:
        return str(body["detail"])
    return str(body)[:200]


def transport_error(exc: httpx.TransportError) -> str:
    """A connection failure in words, e.g. 'ConnectError: [Errno 111] Connection refused'."""
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__

"""What every defence shares: an ASGI wrapper that acts on HTTP requests and passes the rest."""

from __future__ import annotations

import abc

from starlette.types import ASGIApp, Receive, Scope, Send


class HTTPDefence(abc.ABC):
    """Wraps the app; lifespan and other non-HTTP scopes go straight through."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        await self.handle(scope, receive, send)

    @abc.abstractmethod
    async def handle(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Serve one HTTP request through ``self.app``, or answer it here."""

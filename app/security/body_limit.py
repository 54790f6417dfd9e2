"""Request bodies are bounded while they stream in, before any route or sign-in check reads them."""

from __future__ import annotations

import re

from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.responses import JSONResponse
from starlette.types import Message, Receive, Scope, Send

from app.security.asgi import HTTPDefence

KIB = 1024
DEFAULT_LIMIT = 64 * KIB
# Routes whose bodies legitimately run larger: a scale's batch holds up to 500 events.
ROUTE_LIMITS: tuple[tuple[re.Pattern[str], int], ...] = (
    (re.compile(r"^/api/sessions/[^/]+/exercise-events$"), 512 * KIB),
    (re.compile(r"^/api/auth/token$"), 4 * KIB),
    # Motion capture's batch holds up to a minute of 60 Hz frames (about 200 bytes each).
    (re.compile(r"^/api/sessions/[^/]+/pose-samples$"), 1024 * KIB),
)


def limit_for(path: str) -> int:
    """The most bytes a request to ``path`` may send."""
    for pattern, limit in ROUTE_LIMITS:
        if pattern.match(path):
            return limit
    return DEFAULT_LIMIT


class BodyTooLarge(HTTPException):
    """Raised from the body stream: FastAPI passes HTTPExceptions on, so the answer is a 413."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"the request body is larger than this endpoint's {limit} bytes")


class BodyLimitMiddleware(HTTPDefence):
    """413 as soon as a body is declared (Content-Length) or streamed past its route's limit."""

    async def handle(self, scope: Scope, receive: Receive, send: Send) -> None:
        limit = limit_for(scope["path"])
        declared = Headers(scope=scope).get("content-length", "")
        if declared.isdigit() and int(declared) > limit:
            await self._refuse(scope, receive, send, BodyTooLarge(limit))
            return
        received = 0
        started = False

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except BodyTooLarge as too_large:
            # Read outside FastAPI's body parsing (e.g. by a plain Starlette route).
            if started:
                raise
            await self._refuse(scope, receive, send, too_large)

    @staticmethod
    async def _refuse(scope: Scope, receive: Receive, send: Send, error: BodyTooLarge) -> None:
        # Connection: close, so the server need not read the rest of a body it refused.
        response = JSONResponse(
            {"detail": error.detail}, status_code=413, headers={"Connection": "close"}
        )
        await response(scope, receive, send)

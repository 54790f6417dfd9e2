"""Cross-site request forgery: a cookie-signed request that changes something proves it is ours."""

from __future__ import annotations

from urllib.parse import urlsplit

from starlette.datastructures import Headers
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from app.api.deps import TOKEN_COOKIE

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
CSRF_HEADER = "x-attune-csrf"
# The sign-in form is the one body that is not JSON (OAuth2's password form).
FORM_PATHS = frozenset({"/api/auth/token"})


def _cookie_names(headers: Headers) -> set[str]:
    names = set()
    for header in headers.getlist("cookie"):
        for part in header.split(";"):
            names.add(part.split("=", 1)[0].strip())
    return names


def refusal(scope: Scope) -> tuple[int, str] | None:
    """Why this request must be refused as possibly forged (status, message), or None."""
    if scope["type"] != "http" or scope["method"] in SAFE_METHODS:
        return None
    headers = Headers(scope=scope)
    content_type = headers.get("content-type", "").split(";")[0].strip().lower()
    has_body = headers.get("content-length", "0") != "0" or "transfer-encoding" in headers
    if has_body and scope["path"] not in FORM_PATHS and content_type != "application/json":
        return 415, "send the request body as JSON (Content-Type: application/json)"
    # Bearer tokens (API clients, devices) cannot be sent by a foreign page: only the cookie can.
    signed_by_cookie = "authorization" not in headers and TOKEN_COOKIE in _cookie_names(headers)
    if not signed_by_cookie and scope["path"] not in FORM_PATHS:
        return None
    origin = headers.get("origin")
    # Same-site is not enough: a page on another port of this host is same-site.
    if headers.get("sec-fetch-site", "same-origin") not in ("same-origin", "none"):
        return 403, "cross-origin request refused: it must come from Attune's own pages"
    if origin == "null":
        return 403, "cross-origin request refused: the page sending it has no origin"
    if origin and urlsplit(origin).netloc != headers.get("host", ""):
        return 403, f"cross-origin request refused: origin {origin!r} is not this server"
    # The sign-in form carries its own credentials: the cookie does not sign it in.
    if scope["path"] not in FORM_PATHS and headers.get(CSRF_HEADER) != "1":
        return 403, "a request signed in by cookie must send the header X-Attune-CSRF: 1"
    return None


class CSRFMiddleware:
    """Refuses cross-origin and non-JSON state-changing requests before any route runs."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        refused = refusal(scope)
        if refused is None:
            await self.app(scope, receive, send)
            return
        status, message = refused
        await JSONResponse({"detail": message}, status_code=status)(scope, receive, send)

"""Security headers on every answer: what a browser may load, frame, sniff, refer and cache."""

from __future__ import annotations

import base64
import functools
import hashlib
import re

from starlette.datastructures import MutableHeaders
from starlette.types import Message, Receive, Scope, Send

from app.api.static_files import PLOTLY_JS
from app.security.asgi import HTTPDefence


def _csp_hash(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode()).digest()).decode() + "'"


@functools.cache
def dashboard_csp() -> str:
    """The dashboard loads only its own files: no inline script at all, no other origin.

    plotly.js adds <style> elements (one empty, filled through the CSSOM; others with fixed
    text): those exact texts are allowed by hash. It also sets style attributes (d3's
    ``attr("style")``), which CSP cannot allow by hash: style attributes, never script, are
    the one inline thing the dashboard allows.
    """
    texts = ["", *re.findall(r"textContent='([^']*)'", PLOTLY_JS.read_text())]
    hashes = " ".join(sorted({_csp_hash(t) for t in texts}))
    # plotly's full bundle (the only one the plotly package ships) builds some chart code with
    # new Function at run time, so 'unsafe-eval' stays until a strict bundle is served.
    return (
        "default-src 'self'; script-src 'self' 'unsafe-eval'; "
        f"style-src 'self'; style-src-elem 'self' {hashes}; style-src-attr 'unsafe-inline'; "
        "img-src 'self' data: blob:; font-src 'self'; connect-src 'self'; "
        "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
    )


COMMON = {
    "x-content-type-options": "nosniff",
    "x-frame-options": "DENY",
    "referrer-policy": "no-referrer",
    "cross-origin-opener-policy": "same-origin",
    "permissions-policy": "camera=(), microphone=(), geolocation=()",
}


class SecurityHeadersMiddleware(HTTPDefence):
    """Adds the headers; API answers (patient data) are never stored by a browser or proxy."""

    async def handle(self, scope: Scope, receive: Receive, send: Send) -> None:
        api = scope["path"].startswith("/api/")

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                for name, value in COMMON.items():
                    headers.setdefault(name, value)
                # An HTML report sets its own policy (app/reports/router.py).
                headers.setdefault("content-security-policy", dashboard_csp())
                if api:
                    headers["cache-control"] = "no-store"
            await send(message)

        await self.app(scope, receive, send_with_headers)

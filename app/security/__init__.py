"""The HTTP defences every request passes through, outermost first."""

from __future__ import annotations

from fastapi import FastAPI

from app.security.body_limit import BodyLimitMiddleware
from app.security.csrf import CSRFMiddleware
from app.security.headers import SecurityHeadersMiddleware


def install_defences(app: FastAPI) -> None:
    """Headers on every answer; then body size, then CSRF, before any route or sign-in check."""
    # add_middleware puts each new one outside the last: added last runs first.
    app.add_middleware(CSRFMiddleware)
    app.add_middleware(BodyLimitMiddleware)
    app.add_middleware(SecurityHeadersMiddleware)

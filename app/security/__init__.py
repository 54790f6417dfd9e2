"""The HTTP defences every request passes through, outermost first."""

from __future__ import annotations

from fastapi import FastAPI

from app.api.openapi import describe_errors_truly
from app.security.body_limit import BodyLimitMiddleware
from app.security.csrf import CSRFMiddleware
from app.security.headers import SecurityHeadersMiddleware


def install_defences(app: FastAPI) -> None:
    """Headers, body size, CSRF before any route."""
    describe_errors_truly(app)
    # add_middleware puts each new one outside the last: added last runs first.
    app.add_middleware(CSRFMiddleware)
    app.add_middleware(BodyLimitMiddleware)
    app.add_middleware(SecurityHeadersMiddleware)

"""A sign-in over plain HTTP that cannot last: what the person at the tablet should ask for."""

from __future__ import annotations

from starlette.requests import Request

from app.settings import Settings

# Browsers keep a Secure-only cookie on these hosts even over http:// (a secure context).
LOOPBACK = frozenset({"localhost", "127.0.0.1", "::1"})


def lost_sign_in_warning(request: Request, settings: Settings) -> str | None:
    """Plain words for the tablet when its browser will drop the Secure-only sign-in cookie."""
    host = request.url.hostname or ""
    if not settings.cookie_secure or request.url.scheme == "https":
        return None
    if host in LOOPBACK or host.endswith(".localhost"):
        return None
    said = (
        f"The password is right, but this tablet opened Attune without a secure connection "
        f"(http://{request.url.netloc}), so it cannot stay signed in. "
    )
    public = settings.public_url or ""
    if public.startswith("https://"):
        return said + (
            f"Open {public} instead. If that address does not work, ask your administrator to "
            "check Attune's secure connection (HTTPS)."
        )
    return said + (
        "Ask your administrator for Attune's secure address (one that starts with https://), "
        "or to set one up: Attune's guide docs/deploy.md, section “TLS”, says how."
    )

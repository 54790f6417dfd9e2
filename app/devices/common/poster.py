"""Posting the scale's exercise events to the clinic server, and what its answer means.

``POST /api/sessions/{id}/exercise-events`` with the session's scale token. Every answer
falls into one of four outcomes the bridge acts on: Answered (200: one result per event),
Unreachable (no connection, a timeout, 408/425/429, 5xx: try again later), Refused (409/422
and other client errors about the events: those events can never be stored) and Fatal
(401/403 token wrong or expired, 404 session or server path wrong: retrying cannot help).
The bridge's health goes to ``POST /api/sessions/{id}/scale-health`` for the dashboard, the
events the server would not count to ``POST /api/sessions/{id}/held-events``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import httpx

RETRY_STATUSES = {408, 425, 429}
FATAL_STATUSES = {401, 403, 404}
REFUSED_STATUSES = {400, 409, 413, 422}


@dataclass(frozen=True)
class Answered:
    """The server answered for each event: (id, accepted|duplicate|rejected, reason)."""

    results: list[tuple[str, str, str | None]]
    exercise_total: int | None


@dataclass(frozen=True)
class Unreachable:
    """Nothing was stored for sure; the same events are to be sent again later."""

    reason: str


@dataclass(frozen=True)
class Refused:
    """The server refused the request and stored nothing; these events will never do."""

    status: int
    reason: str


@dataclass(frozen=True)
class Fatal:
    """Wrong or expired token, session gone, wrong URL: the bridge must stop."""

    status: int
    reason: str


Outcome = Answered | Unreachable | Refused | Fatal


def health_report(health: dict[str, Any]) -> dict[str, Any]:
    """The server's ScaleHealthIn body from the bridge's health() dict."""
    scale = health["scale"]
    return {
        "status": health["status"],
        "problems": [p[:200] for p in health["problems"][:20]],
        "spool": health["spool"]["pending"],
        "held": health["spool"].get("held", 0),
        "last_reading_grams": scale["last_stable_grams"],
        "seconds_since_reading": scale["seconds_since_reading"],
    }


def _detail(response: httpx.Response) -> str:
    try:
        body = response.json()
    except ValueError:
        return response.text.strip()[:200] or response.reason_phrase
    if isinstance(body, dict) and "detail" in body:
        return str(body["detail"])
    return str(body)[:200]


class ExercisePoster:
    """The bridge's connection to one session on the server, with the scale token."""

    def __init__(
        self,
        server: str,
        session_id: int,
        token: str,
        *,
        timeout: float = 5.0,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        self.server = server.rstrip("/")
        self.session_id = session_id
        self.health_error: str | None = None
        self.client = httpx.Client(
            base_url=self.server,
            headers={"Authorization": f"Bearer {token}"},
            timeout=httpx.Timeout(timeout, connect=min(timeout, 3.0)),
            transport=transport,
        )

    @property
    def events_url(self) -> str:
        return f"/api/sessions/{self.session_id}/exercise-events"

    def post(self, events: list[dict[str, Any]]) -> Outcome:
        """Send events in one request and classify the answer."""
        try:
            response = self.client.post(self.events_url, json={"events": events})
        except httpx.TransportError as exc:
            return Unreachable(f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)
        status = response.status_code
        if status == 200:
            try:
                body = response.json()
                results = [(r["id"], r["status"], r.get("reason")) for r in body["results"]]
            except (ValueError, KeyError, TypeError):
                return Unreachable(
                    f"the server's answer is not an exercise result: {_detail(response)}"
                )
            return Answered(results, body.get("exercise_total"))
        detail = _detail(response)
        if status >= 500 or status in RETRY_STATUSES:
            return Unreachable(f"HTTP {status}: {detail}")
        if status in REFUSED_STATUSES:
            return Refused(status, detail)
        if status in FATAL_STATUSES:
            return Fatal(status, detail)
        where = response.headers.get("location")
        hint = f" (redirected to {where}: use that as --server)" if where else ""
        return Fatal(status, f"unexpected answer HTTP {status}{hint}: {detail}")

    def server_up(self) -> bool:
        """Whether ``GET /api/health`` answers 200."""
        try:
            return self.client.get("/api/health").status_code == 200
        except httpx.TransportError:
            return False

    def post_health(self, health: dict[str, Any]) -> bool:
        """Send the bridge's health (ScaleBridge.health()) to the dashboard; False if not taken."""
        try:
            response = self.client.post(
                f"/api/sessions/{self.session_id}/scale-health", json=health_report(health)
            )
        except httpx.TransportError as exc:
            self.health_error = f"{type(exc).__name__}: {exc}"
            return False
        self.health_error = (
            None if response.is_success else f"HTTP {response.status_code}: {_detail(response)}"
        )
        return response.is_success

    def post_held(self, events: list[dict[str, Any]]) -> dict[str, str] | None:
        """Report held events; {id: held|accepted|discarded}, or None if not answered."""
        try:
            response = self.client.post(
                f"/api/sessions/{self.session_id}/held-events", json={"events": events}
            )
            if response.status_code == 200:
                return {r["id"]: r["status"] for r in response.json()["results"]}
        except (httpx.TransportError, ValueError, KeyError, TypeError):
            return None
        return None

    def close(self) -> None:
        self.client.close()

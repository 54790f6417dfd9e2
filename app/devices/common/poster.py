"""Posting a device's events to the clinic server in idempotent batches, and what the answer means.

``POST /api/sessions/{id}/<events path>`` with the session's device token and
``{"events": [...]}``, each event carrying its idempotency key ``id``. Every answer falls into
one of four outcomes the device acts on: Answered (200: one result per event), Unreachable (no
connection, a timeout, 408/425/429, 5xx: try again later), Refused (409/422 and other client
errors about the events: those events can never be stored) and Fatal (401/403 token wrong or
expired, 404 session or server path wrong: retrying cannot help). A device whose endpoint
takes another body (motion capture's pose batches) sends it with ``answer`` and its own reader.
A bridge's health goes to ``health_path`` for the dashboard, what it holds to ``held_path``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import httpx

from app.devices.common.http import detail, device_client, transport_error

RETRY_STATUSES = {408, 425, 429}
FATAL_STATUSES = {401, 403, 404}
REFUSED_STATUSES = {400, 409, 413, 422}

T = TypeVar("T")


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
    """Wrong or expired token, session gone, wrong URL: the device must stop."""

    status: int
    reason: str


Outcome = Answered | Unreachable | Refused | Fatal


def classify(response: httpx.Response) -> Unreachable | Refused | Fatal | None:
    """What an answer other than 200 means for the events sent; None for a 200."""
    status = response.status_code
    if status == 200:
        return None
    reason = detail(response)
    if status >= 500 or status in RETRY_STATUSES:
        return Unreachable(f"HTTP {status}: {reason}")
    if status in REFUSED_STATUSES:
        return Refused(status, reason)
    if status in FATAL_STATUSES:
        return Fatal(status, reason)
    where = response.headers.get("location")
    hint = f" (redirected to {where}: use that as --server)" if where else ""
    return Fatal(status, f"unexpected answer HTTP {status}{hint}: {reason}")


def _read_results(body: Any) -> Answered:
    """The event results of a 200 answer; KeyError or TypeError if it is not one."""
    results = [(r["id"], r["status"], r.get("reason")) for r in body["results"]]
    return Answered(results, body.get("exercise_total"))


class EventPoster:
    """A device's connection to one session on the server, with the device's token."""

    events_path: str  # each device's endpoint under the session, e.g. "exercise-events"
    health_path: str  # where its health goes, e.g. "scale-health"
    held_path: str  # where it reports what it holds: "held-events"
    held_field = "events"  # the held report's list in the body
    health_error: str | None = None  # why the last health report was not taken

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
        self.client = device_client(self.server, token, timeout=timeout, transport=transport)
        self.events_url = f"{self.session_url}/{self.events_path}"

    @property
    def session_url(self) -> str:
        return f"/api/sessions/{self.session_id}"

    def post(self, events: list[dict[str, Any]]) -> Outcome:
        """Send events in one request and classify the answer."""
        return self.answer({"events": events}, _read_results, "an event result")

    def answer(
        self, body: dict[str, Any], read: Callable[[Any], T], what: str
    ) -> T | Unreachable | Refused | Fatal:
        """POST ``body`` to the events path; ``read`` turns a 200's JSON into the outcome."""
        response = self.send(self.events_url, body)
        if not isinstance(response, httpx.Response):
            return response
        failed = classify(response)
        if failed is not None:
            return failed
        try:
            return read(response.json())
        except (ValueError, KeyError, TypeError):
            return Unreachable(f"the server's answer is not {what}: {detail(response)}")

    def send(self, path: str, body: dict[str, Any]) -> httpx.Response | Unreachable:
        """POST ``body`` to ``path``; Unreachable when no answer came."""
        try:
            return self.client.post(path, json=body)
        except httpx.TransportError as exc:
            return Unreachable(transport_error(exc))

    def health_report(self, health: dict[str, Any]) -> dict[str, Any]:
        """The server's health body from the bridge's health() dict."""
        raise NotImplementedError

    def post_health(self, health: dict[str, Any]) -> bool:
        """Send the bridge's health to the dashboard; False if it was not taken."""
        response = self.send(f"{self.session_url}/{self.health_path}", self.health_report(health))
        if isinstance(response, Unreachable):
            self.health_error = response.reason
            return False
        self.health_error = (
            None if response.is_success else f"HTTP {response.status_code}: {detail(response)}"
        )
        return response.is_success

    def post_held(self, held: list[dict[str, Any]]) -> dict[str, str] | None:
        """Report what the bridge holds; {id: held|accepted|discarded}, or None if not answered."""
        response = self.send(f"{self.session_url}/{self.held_path}", {self.held_field: held})
        if not isinstance(response, httpx.Response) or response.status_code != 200:
            return None
        try:
            return {r["id"]: r["status"] for r in response.json()["results"]}
        except (ValueError, KeyError, TypeError):
            return None

    def held_decisions(self) -> dict[str, str] | None:
        """What became of the events held in the session, {id: status}; None if not answered."""
        try:
            response = self.client.get(f"{self.session_url}/{self.held_path}")
        except httpx.TransportError:
            return None
        if response.status_code != 200:
            return None
        try:
            return {r["id"]: r["status"] for r in response.json()["results"]}
        except (ValueError, KeyError, TypeError):
            return None

    def close(self) -> None:
        self.client.close()

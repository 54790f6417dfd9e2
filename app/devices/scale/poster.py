"""The scale bridge's connection to a session: its exercise events, its health, its held events.

Exercises go to ``POST /api/sessions/{id}/exercise-events`` (app/devices/common/poster.py
says what each answer means), the bridge's health to ``/scale-health`` for the dashboard, the
events the server would not count to ``/held-events``.
"""

from __future__ import annotations

from typing import Any

import httpx

from app.devices.common.http import detail, transport_error
from app.devices.common.poster import EventPoster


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


class ExercisePoster(EventPoster):
    """The bridge's connection to one session on the server, with the scale token."""

    events_path = "exercise-events"
    health_error: str | None = None  # why the last health report was not taken

    def post_health(self, health: dict[str, Any]) -> bool:
        """Send the bridge's health (ScaleBridge.health()) to the dashboard; False if not taken."""
        try:
            response = self.client.post(
                f"{self.session_url}/scale-health", json=health_report(health)
            )
        except httpx.TransportError as exc:
            self.health_error = transport_error(exc)
            return False
        self.health_error = (
            None if response.is_success else f"HTTP {response.status_code}: {detail(response)}"
        )
        return response.is_success

    def post_held(self, events: list[dict[str, Any]]) -> dict[str, str] | None:
        """Report held events; {id: held|accepted|discarded}, or None if not answered."""
        try:
            response = self.client.post(f"{self.session_url}/held-events", json={"events": events})
            if response.status_code == 200:
                return {r["id"]: r["status"] for r in response.json()["results"]}
        except (httpx.TransportError, ValueError, KeyError, TypeError):
            return None
        return None

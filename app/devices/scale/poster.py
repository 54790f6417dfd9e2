"""The scale bridge's connection to a session: its exercise events, its health, its held events.

Exercises go to ``POST /api/sessions/{id}/exercise-events`` (app/devices/common/poster.py
says what each answer means), the bridge's health to ``/scale-health`` for the dashboard, the
events the server would not count to ``/held-events``.
"""

from __future__ import annotations

from typing import Any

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
    health_path = "scale-health"
    held_path = "held-events"

    def health_report(self, health: dict[str, Any]) -> dict[str, Any]:
        return health_report(health)

"""The motion-capture bridge's connection to a session: pose batches with the mocap token.

``POST /api/sessions/{id}/pose-samples`` takes ``{"batch_id", "samples"}`` and answers with
the batch's result (accepted, duplicate, or rejected with the reason, and per sample what
was refused); every other answer means what app/devices/common/poster.py says. Its health
goes to ``/mocap-health`` for the dashboard, the frames it holds to ``/held-frames``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from app.devices.common.poster import EventPoster, Fatal, Refused, Unreachable


@dataclass(frozen=True)
class BatchAnswered:
    """The server's result for one batch (app/sessions/mocap.py PoseResults)."""

    result: dict[str, Any]

    @property
    def status(self) -> str:
        return str(self.result["status"])


BatchOutcome = BatchAnswered | Unreachable | Refused | Fatal


class PosePoster(EventPoster):
    """A motion-capture device's connection to one session, with the session's mocap token."""

    events_path = "pose-samples"
    health_path = "mocap-health"
    held_path = "held-frames"
    held_field = "batches"

    def health_report(self, health: dict[str, Any]) -> dict[str, Any]:
        """The server's MocapHealthIn body from MocapBridge.health()."""
        source, server = health["source"], health["server"]
        return {
            "status": health["status"],
            "problems": [p[:200] for p in health["problems"][:20]],
            "spool": health["spool"]["pending"],
            "held": health["spool"]["held"],
            "frames_read": source["frames_read"],
            "frames_refused": server["samples_rejected"],
            "seconds_since_frame": source["seconds_since_frame"],
        }

    def post_batch(self, batch: dict[str, Any]) -> BatchOutcome:
        """Send one spooled batch; what the answer means."""
        body = {"batch_id": batch["id"], "samples": batch["samples"]}
        return self.answer(body, _read_batch, "a pose result")


def _read_batch(result: Any) -> BatchAnswered:
    """A batch's result from a 200 answer; ValueError, KeyError or TypeError if it is not one."""
    if result["status"] not in ("accepted", "duplicate", "rejected"):
        raise ValueError(result["status"])
    return BatchAnswered(result)

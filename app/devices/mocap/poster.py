"""The motion-capture bridge's connection to a session: pose batches with the mocap token.

``POST /api/sessions/{id}/pose-samples`` takes ``{"batch_id", "samples"}`` and answers with
the batch's result (accepted, duplicate, or rejected with the reason, and per sample what
was refused); every other answer means what app/devices/common/poster.py says.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import httpx

from app.devices.common.http import detail
from app.devices.common.poster import EventPoster, Fatal, Refused, Unreachable, classify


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

    def __init__(
        self,
        server: str,
        session_id: int,
        token: str,
        *,
        timeout: float = 5.0,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        super().__init__(
            server,
            session_id,
            token,
            events_path="pose-samples",
            timeout=timeout,
            transport=transport,
        )

    def post_batch(self, batch: dict[str, Any]) -> BatchOutcome:
        """Send one spooled batch; what the answer means."""
        response = self.send(
            self.events_url, {"batch_id": batch["id"], "samples": batch["samples"]}
        )
        if not isinstance(response, httpx.Response):
            return response
        failed = classify(response)
        if failed is not None:
            return failed
        try:
            result = response.json()
            if result["status"] not in ("accepted", "duplicate", "rejected"):
                raise ValueError(result["status"])
        except (ValueError, KeyError, TypeError):
            return Unreachable(f"the server's answer is not a pose result: {detail(response)}")
        return BatchAnswered(result)

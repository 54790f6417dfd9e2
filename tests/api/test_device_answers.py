"""Device endpoints do not tell which session ids exist."""

from __future__ import annotations

import pytest

from app.api.ids import MAX_ID


@pytest.mark.parametrize(
    ("method", "suffix", "body"),
    [
        (
            "POST",
            "/exercise-events",
            {"events": [{"id": "e", "occurred_at": "2025-03-03T09:00:00+00:00"}]},
        ),
        ("POST", "/scale-health", {"status": "ok"}),
        ("POST", "/robot-status", {"command_version": 0, "healthy": True}),
        ("GET", "/robot-command", None),
    ],
)
def test_a_missing_session_answers_like_a_wrong_token(client, running, method, suffix, body):
    client.cookies.clear()
    bad = {"Authorization": "Bearer not-the-token"}
    answers = []
    for session_id in (running.id, running.id + 1000, MAX_ID):
        response = client.request(
            method, f"/api/sessions/{session_id}{suffix}", headers=bad, json=body
        )
        detail = response.json()["detail"].replace(str(session_id), "N")
        answers.append((response.status_code, detail))
    assert answers[0] == answers[1] == answers[2]
    assert answers[0][0] == 403

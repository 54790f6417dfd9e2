"""Bodies past their route's limit are refused with a 413, before sign-in is checked."""

from __future__ import annotations

from collections.abc import Iterator

from app.security.body_limit import DEFAULT_LIMIT, limit_for


def chunks(total: int, size: int = 64 * 1024) -> Iterator[bytes]:
    """A chunked body (no Content-Length), as a streaming attacker sends it."""
    sent = 0
    while sent < total:
        yield b"x" * min(size, total - sent)
        sent += size


def test_an_unauthenticated_oversize_body_is_a_413_not_a_401(client):
    client.cookies.clear()
    declared = client.post(
        "/api/patients",
        content=b"x" * (DEFAULT_LIMIT + 1),
        headers={"Content-Type": "application/json"},
    )
    assert declared.status_code == 413
    assert str(DEFAULT_LIMIT) in declared.json()["detail"]
    streamed = client.post(
        "/api/sessions/1/notes",
        content=chunks(4 * DEFAULT_LIMIT),
        headers={"Content-Type": "application/json"},
    )
    assert streamed.status_code == 413


def test_a_body_within_the_limit_reaches_the_sign_in_check(client):
    client.cookies.clear()
    response = client.post("/api/patients", json={"code": "P-1"})
    assert response.status_code == 401


def test_a_scale_batch_may_be_larger_than_other_bodies(client, running):
    # 500 events (the batch maximum) with long ids: above the default limit, within the batch's.
    events = [running.event(f"{i:0>120}", 1) for i in range(500)]
    client.cookies.clear()
    response = client.post(
        running.url("/exercise-events"), headers=running.scale, json={"events": events}
    )
    assert len(response.request.content) > DEFAULT_LIMIT
    assert response.status_code == 200, response.text
    assert limit_for(running.url("/exercise-events")) > DEFAULT_LIMIT
    too_big = client.post(
        running.url("/exercise-events"),
        headers={**running.scale, "Content-Type": "application/json"},
        content=chunks(limit_for(running.url("/exercise-events")) + 1),
    )
    assert too_big.status_code == 413

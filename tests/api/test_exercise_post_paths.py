"""The scale's post answers alike however plainly it is sent (its lean path, unit_of_work.py)."""

from __future__ import annotations

import json


def _post(client, path: str, headers: dict[str, str], body: object):
    return client.post(path, headers=headers, content=json.dumps(body))


def test_a_less_plain_post_sees_what_a_plain_one_stored(client, running):
    token = running.created["scale_token"]
    batch = {"events": [running.event("e1", 5)]}
    plain = {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}
    unusual = {
        "Authorization": f"bearer {token}",
        "Content-Type": "application/json; charset=utf-8",
    }
    first = _post(client, running.url("/exercise-events"), plain, batch)
    again = _post(client, f"/api/sessions/0{running.id}/exercise-events", unusual, batch)
    assert first.status_code == again.status_code == 200, (first.text, again.text)
    assert [r["status"] for r in first.json()["results"]] == ["accepted"]
    assert [r["status"] for r in again.json()["results"]] == ["duplicate"]
    assert first.json()["exercise_total"] == again.json()["exercise_total"] == 1


def test_a_plain_post_with_a_bad_body_gets_the_field_and_nothing_stored(client, running):
    plain = {**running.scale, "Content-Type": "application/json"}
    bad = {"events": [{**running.event("e1", 5), "count": "many"}]}
    response = _post(client, running.url("/exercise-events"), plain, bad)
    assert response.status_code == 422, response.text
    assert "count" in response.text
    broken = client.post(running.url("/exercise-events"), headers=plain, content=b'{"events": [')
    assert broken.status_code == 422, broken.text
    assert running.read()["exercise_total"] == 0


def test_a_plain_post_to_an_id_past_the_range_is_a_422(client, running):
    plain = {**running.scale, "Content-Type": "application/json"}
    batch = {"events": [running.event("e1", 5)]}
    response = _post(client, "/api/sessions/99999999999/exercise-events", plain, batch)
    assert response.status_code == 422, response.text
    assert "session_id" in response.text

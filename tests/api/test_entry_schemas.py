"""Each input's schema is named once, by its entry type: the API and the import read that one."""

from __future__ import annotations

import json

import pytest

from app.cli import main
from app.sessions.entry_types import ENTRY_TYPES, INPUTS
from app.sessions.schemas import ExerciseEventIn, HeldDecision

# Each input's endpoint, and where in its body the input's schema sits ("events": a batch).
ENDPOINTS = {
    "created": ("POST", "/api/sessions", "settings"),
    "started": ("POST", "/api/sessions/{session_id}/start", None),
    "exercise_counted": ("POST", "/api/sessions/{session_id}/exercise-events", "events"),
    "clock": ("POST", "/api/sessions/{session_id}/clock", None),
    "paused": ("POST", "/api/sessions/{session_id}/pause", None),
    "resumed": ("POST", "/api/sessions/{session_id}/resume", None),
    "clinician_override": ("POST", "/api/sessions/{session_id}/override", None),
    "override_cleared": ("DELETE", "/api/sessions/{session_id}/override", None),
    "learning_frozen": ("POST", "/api/sessions/{session_id}/freeze", None),
    "learning_unfrozen": ("POST", "/api/sessions/{session_id}/unfreeze", None),
    "note": ("POST", "/api/sessions/{session_id}/notes", None),
    "survey": ("POST", "/api/sessions/{session_id}/survey", None),
    "stopped": ("POST", "/api/sessions/{session_id}/stop", None),
    "aborted": ("POST", "/api/sessions/{session_id}/abort", None),
    "scale_health": ("POST", "/api/sessions/{session_id}/scale-health", None),
    "robot_status": ("POST", "/api/sessions/{session_id}/robot-status", None),
    "mocap_health": ("POST", "/api/sessions/{session_id}/mocap-health", None),
    "pose_held": ("POST", "/api/sessions/{session_id}/held-frames", "batches"),
    "exercise_held": ("POST", "/api/sessions/{session_id}/held-events", "events"),
    "held_resolved": ("POST", "/api/sessions/{session_id}/held-events/{event_id}/accept", None),
    "pose_sampled": ("POST", "/api/sessions/{session_id}/pose-samples", None),
    "exercise_counted_late": (
        "POST",
        "/api/sessions/{session_id}/held-events/{event_id}/accept",
        None,
    ),
}
# Entries made by a clinician's decision on a held event: the decision is in the path, who
# decided is the sign-in, and the late count is the held event as the bridge sent it.
DECIDED = {"held_resolved": HeldDecision, "exercise_counted_late": ExerciseEventIn}


def _name(schema: dict) -> str | None:
    """The component a schema refers to: `At | None` is At, a list of X is X."""
    if "$ref" in schema:
        return schema["$ref"].rsplit("/", 1)[1]
    if "items" in schema:
        return _name(schema["items"])
    names = {_name(s) for s in schema.get("anyOf", ())} - {None}
    return names.pop() if len(names) == 1 else None


def body_model(openapi: dict, method: str, path: str, inner: str | None) -> str | None:
    """The model the endpoint validates its input with, as the published API says."""
    operation = openapi["paths"][path][method.lower()]
    if "requestBody" not in operation:
        return None
    name = _name(operation["requestBody"]["content"]["application/json"]["schema"])
    if inner is not None:
        name = _name(openapi["components"]["schemas"][name]["properties"][inner])
    return name


def test_every_input_names_its_endpoint_schema(client):
    assert set(ENDPOINTS) == set(INPUTS)
    openapi = client.get("/openapi.json").json()
    for name, (method, path, inner) in ENDPOINTS.items():
        schema = ENTRY_TYPES[name].schema
        read = body_model(openapi, method, path, inner)
        if name in DECIDED:
            assert (read, schema.model) == (None, DECIDED[name]), name
        elif schema is None:  # no body: its entry holds only what the machine derives
            assert read is None, name
        else:
            assert read == schema.model.__name__, (name, schema, read)


def test_only_server_records_have_no_schema():
    assert [t.name for t in ENTRY_TYPES.values() if t.input and t.schema is None] == [
        "override_cleared"
    ]


@pytest.fixture
def target(settings, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.database_url)
    return settings


def held_export(running, client) -> dict:
    """A stopped session whose scale bridge held an event that the clinician then accepted."""
    event = {**running.event("h-1", 4), "reason": "the scale's clock was off"}
    answer = client.post(
        running.url("/held-events"), headers=running.scale, json={"events": [event]}
    )
    assert answer.status_code == 200, answer.text
    accepted = client.post(running.url("/held-events/h-1/accept"), headers=running.clinician)
    assert accepted.status_code == 200, accepted.text
    running.control("stop", at=running.at(60))
    report = client.get(
        running.url("/report"), params={"format": "json"}, headers=running.clinician
    )
    assert report.status_code == 200, report.text
    document = report.json()
    assert {"exercise_held", "held_resolved"} <= {e["type"] for e in document["events"]}
    document["patient"]["code"] = "P-ELSEWHERE"  # as if another clinic's patient
    return document


def test_a_session_with_held_events_imports(running, client, bob, target, tmp_path, capsys):
    path = tmp_path / "held.json"
    path.write_text(json.dumps(held_export(running, client)))
    code = main(["session", "import", str(path), "--clinician", "bob"])
    out, err = capsys.readouterr()
    assert (code, err) == (0, ""), err
    assert "imported session" in out


@pytest.mark.parametrize(
    ("type", "change", "says"),
    [
        ("exercise_held", {"count": 10**15}, "count"),
        ("exercise_held", {"reason": ""}, "reason"),
        ("held_resolved", {"resolution": "kept"}, "resolution"),
        ("held_resolved", {"by": "x" * 65}, "by"),
    ],
)
def test_an_import_checks_held_entries_with_the_apis_schema(
    running, client, bob, target, tmp_path, capsys, type, change, says
):
    document = held_export(running, client)
    entry = next(e for e in document["events"] if e["type"] == type)
    entry["data"].update(change)
    path = tmp_path / "hostile.json"
    path.write_text(json.dumps(document))
    code = main(["session", "import", str(path), "--clinician", "bob"])
    out, err = capsys.readouterr()
    assert (code, out) == (2, "")
    assert f"({type}) is not what the API accepts: {says}" in err, err

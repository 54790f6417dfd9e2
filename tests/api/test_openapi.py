"""The OpenAPI schema describes every endpoint and every field, for the scale, robot and UI."""

# FastAPI's own error models: not ours to describe.
BUILT_IN = {"HTTPValidationError", "ValidationError"}


def test_every_endpoint_has_a_summary_and_every_field_a_description(client):
    schema = client.get("/openapi.json").json()
    missing = []
    for path, operations in schema["paths"].items():
        for method, operation in operations.items():
            if not operation.get("summary"):
                missing.append(f"{method.upper()} {path}: no summary")
            for parameter in operation.get("parameters", []):
                if not parameter.get("description") and parameter["name"] not in (
                    "session_id",
                    "patient_id",
                ):
                    missing.append(f"{method.upper()} {path}: parameter {parameter['name']}")
    for name, component in schema["components"]["schemas"].items():
        if name in BUILT_IN or name.startswith("Body_"):
            continue
        for field, spec in component.get("properties", {}).items():
            if not spec.get("description"):
                missing.append(f"{name}.{field}")
    assert missing == []


def test_the_issue_paths_are_all_there(client):
    paths = client.get("/openapi.json").json()["paths"]
    for path, method in [
        ("/api/auth/token", "post"),
        ("/api/patients", "post"),
        ("/api/patients", "get"),
        ("/api/patients/{patient_id}", "get"),
        ("/api/patients/{patient_id}/intake", "post"),
        ("/api/sessions", "post"),
        ("/api/sessions/{session_id}/start", "post"),
        ("/api/sessions/{session_id}/pause", "post"),
        ("/api/sessions/{session_id}/resume", "post"),
        ("/api/sessions/{session_id}/stop", "post"),
        ("/api/sessions/{session_id}/exercise-events", "post"),
        ("/api/sessions/{session_id}/clock", "post"),
        ("/api/sessions/{session_id}", "get"),
        ("/api/sessions/{session_id}/robot-command", "get"),
        ("/api/sessions/{session_id}/events", "get"),
        ("/api/sessions/{session_id}/stream", "get"),
        ("/api/sessions/{session_id}/timeline", "get"),
        ("/api/sessions/{session_id}/survey", "post"),
        ("/api/health", "get"),
    ]:
        assert method in paths.get(path, {}), (method, path)

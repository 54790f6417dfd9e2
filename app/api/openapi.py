"""The OpenAPI schema says what the API really answers: its 422 is a message and a list, and
every error a route can give is documented (tests/api/test_schemathesis.py checks both)."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI

# What app/api/errors.py answers for a request it cannot validate (FastAPI's default differs).
VALIDATION_ERROR = {
    "title": "ValidationError",
    "type": "object",
    "required": ["detail"],
    "properties": {
        "detail": {"type": "string", "description": "what was wrong, field by field"},
        "errors": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["field", "message"],
                "properties": {"field": {"type": "string"}, "message": {"type": "string"}},
            },
        },
    },
}


ERROR = {
    "title": "Error",
    "type": "object",
    "required": ["detail"],
    "properties": {"detail": {"type": "string", "description": "what is wrong, in words"}},
}
# What a route can answer beside its own success, whoever wrote it: the defences before it
# (app/security), the sign-in, the ids it names, the state it changes, the database. A route's
# own `responses=` describes a code more closely, and wins.
ERRORS = {
    401: "not signed in, or the sign-in or device token is wrong or has expired",
    403: "not allowed: the role, another session's device token, or a cross-origin request",
    404: "no such item, or not the signed-in clinician's",
    409: "the item's present state does not allow it (e.g. the session has ended)",
    413: "the request body is larger than this endpoint takes",
    415: "the request body is not JSON",
    422: "the request is not valid: the message says what is wrong",
    503: "the database is busy or cannot answer: nothing was stored, try again (Retry-After)",
}


def _error_codes(path: str, method: str, operation: dict[str, Any]) -> list[int]:
    """The codes of ERRORS this operation can answer, from what it takes."""
    codes = [503]
    parameters = operation.get("parameters", [])
    if operation.get("security"):
        codes += [401, 403]
    names_an_item = "{" in path or any(p["name"].endswith("_id") for p in parameters)
    if names_an_item or "requestBody" in operation:
        codes.append(404)
    if parameters or "requestBody" in operation:
        codes.append(422)
    if method != "get":
        codes += [403, 409, 413, 415, 422]
    return sorted(set(codes))


def document_errors(schema: dict[str, Any]) -> None:
    """Add each operation's possible errors (ERRORS) that it does not describe itself."""
    schema.setdefault("components", {}).setdefault("schemas", {})["Error"] = ERROR
    for path, operations in schema.get("paths", {}).items():
        for method, operation in operations.items():
            responses = operation.setdefault("responses", {})
            for code in _error_codes(path, method, operation):
                answer = responses.setdefault(str(code), {"description": ERRORS[code]})
                if code != 422:
                    answer.setdefault(
                        "content",
                        {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}},
                    )
            if "422" in responses and "content" not in responses["422"]:
                responses["422"]["content"] = {
                    "application/json": {
                        "schema": {"$ref": "#/components/schemas/HTTPValidationError"}
                    }
                }


def describe_errors_truly(app: FastAPI) -> None:
    """Replace FastAPI's generated 422 schema with the one the error handler answers."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = generate()
            schemas = schema.get("components", {}).get("schemas", {})
            schemas["HTTPValidationError"] = VALIDATION_ERROR
            schemas.pop("ValidationError", None)
            document_errors(schema)
        return app.openapi_schema  # type: ignore[return-value]

    app.openapi = openapi  # type: ignore[method-assign]

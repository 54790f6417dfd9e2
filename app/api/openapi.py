"""The OpenAPI schema says what the API really answers: its 422 is a message and a list."""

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


def describe_errors_truly(app: FastAPI) -> None:
    """Replace FastAPI's generated 422 schema with the one the error handler answers."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = generate()
            schemas = schema.get("components", {}).get("schemas", {})
            schemas["HTTPValidationError"] = VALIDATION_ERROR
            schemas.pop("ValidationError", None)
        return app.openapi_schema  # type: ignore[return-value]

    app.openapi = openapi  # type: ignore[method-assign]

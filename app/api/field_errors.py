"""Validation errors in a clinician's words, from pydantic's error type, its context and a label.

A field's label comes from its name ("birth_year" is "Birth year"); a name that ends in a
unit carries it ("window_seconds" is the window's length in seconds), so a bound reads
"Window length must be at least 5 seconds".
"""

from __future__ import annotations

from typing import Any

# Unit suffixes of field names: the words the label takes, and the unit a number gets.
UNITS = {
    "seconds": ("length", "seconds"),
    "minutes": ("length", "minutes"),
    "grams": ("", "grams"),
    "mm": ("", "mm"),
}
LOCATIONS = ("body", "query", "path")


def field_of(loc: tuple) -> str:
    """Where the error is, for the frontend: ``settings.window_seconds``, ``events.0.count``."""
    parts = [str(p) for p in loc if p not in LOCATIONS]
    return ".".join(parts) or "body"


def _label_and_unit(loc: tuple) -> tuple[str, str]:
    names = [p for p in loc if isinstance(p, str) and p not in LOCATIONS]
    if not names:
        return "The request", ""
    words = names[-1].split("_")
    unit = ""
    if len(words) > 1 and words[-1] in UNITS:
        noun, unit = UNITS[words.pop()]
        words += [noun] if noun else []
    label = " ".join(words)
    return label[:1].upper() + label[1:], unit


def _number(value: Any, unit: str = "") -> str:
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    return f"{value} {unit}".strip()


def _items(count: int) -> str:
    return "1 item" if count == 1 else f"{count} items"


def message_of(error: dict[str, Any]) -> str:
    """One pydantic error as a sentence a clinician can act on."""
    kind, ctx = error["type"], error.get("ctx") or {}
    label, unit = _label_and_unit(tuple(error["loc"]))
    given = error.get("input")
    # Only a number is echoed: text may be something typed into the wrong field (a name).
    got = f" (got {_number(given)})" if isinstance(given, int | float) else ""
    bounds = {
        "greater_than_equal": ("at least", "ge"),
        "greater_than": ("more than", "gt"),
        "less_than_equal": ("at most", "le"),
        "less_than": ("less than", "lt"),
    }
    if kind in bounds:
        words, key = bounds[kind]
        return f"{label} must be {words} {_number(ctx[key], unit)}{got}"
    if kind == "string_too_short":
        if ctx.get("min_length") == 1:
            return f"{label} cannot be empty"
        return f"{label} needs at least {ctx['min_length']} characters"
    if kind == "string_too_long":
        return f"{label} takes at most {ctx['max_length']} characters"
    if kind == "too_short":
        return f"{label} takes at least {_items(ctx['min_length'])}"
    if kind == "too_long":
        return f"{label} takes at most {_items(ctx['max_length'])}"
    simple = {
        "missing": "is required",
        "extra_forbidden": "is not something this form takes",
        "int_parsing": "must be a whole number",
        "int_type": "must be a whole number",
        "int_from_float": "must be a whole number",
        "float_parsing": "must be a number",
        "float_type": "must be a number",
        "finite_number": "must be a finite number",
        "bool_parsing": "must be yes or no (true or false)",
        "bool_type": "must be yes or no (true or false)",
        "string_type": "must be text",
        "dict_type": "must be a set of named values",
        "list_type": "must be a list",
        "string_pattern_mismatch": "is not in the expected form",
        "datetime_parsing": "must be a date and time, e.g. 2026-05-01T14:05:00+02:00",
        "datetime_type": "must be a date and time, e.g. 2026-05-01T14:05:00+02:00",
        "datetime_from_date_parsing": "must be a date and time, e.g. 2026-05-01T14:05:00+02:00",
        "timezone_aware": "needs its time zone offset, e.g. 2026-05-01T14:05:00+02:00",
        "date_parsing": "must be a date, e.g. 2026-05-01",
        "date_from_datetime_parsing": "must be a date, e.g. 2026-05-01",
    }
    if kind in simple:
        return f"{label} {simple[kind]}"
    if kind in ("literal_error", "enum"):
        return f"{label} must be one of {ctx['expected']}"
    if kind == "value_error":
        # A validator's own sentence, already in words.
        return str(ctx.get("error", error["msg"]))
    return error["msg"]

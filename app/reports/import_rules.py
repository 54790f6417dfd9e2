"""What an imported log must satisfy: the API's own schemas and rules for every input entry.

`attune session import` writes only what the API would have accepted: each logged input is
validated with the schema of the endpoint that logs it, the settings with SessionCreate's,
survey and override levels with the session's parameter space. The file is bounded in size
and depth, and non-standard JSON (NaN, Infinity) is refused.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from datetime import datetime
from typing import Any

from pydantic import BaseModel, ValidationError

from app.adaptation.errors import AdaptationError
from app.adaptation.space import Space
from app.errors import Invalid
from app.patients.schemas import PatientCreate
from app.sessions.robot_status import RobotStatusIn
from app.sessions.schemas import (
    ExerciseEventIn,
    NoteIn,
    OverrideIn,
    ScaleHealthIn,
    SessionSettingsIn,
    StopIn,
    SurveyIn,
)

MAX_FILE_BYTES = 64 * 1024 * 1024
MAX_DEPTH = 32
MAX_ENTRIES = 200_000
# Inputs whose data is nothing but what the machine derives (compared exactly on replay).
DERIVED_ONLY = frozenset(
    {"started", "clock", "paused", "resumed", "override_cleared"}
    | {"learning_frozen", "learning_unfrozen"}
)


class ImportRefused(Invalid):
    """A file that cannot be imported; the message says why. Nothing was stored."""


def _no_constant(name: str) -> Any:
    raise ImportRefused(
        f"the file holds {name}, which is not standard JSON and no Attune export holds; "
        "it may come from a damaged or hand-made file"
    )


def _depth(value: Any) -> int:
    """How deeply ``value`` nests, counted without recursion."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        children = (
            item.values() if isinstance(item, dict) else item if isinstance(item, list) else ()
        )
        stack.extend((child, depth + 1) for child in children)
    return deepest


def parse(raw: bytes | str) -> Any:
    """The file as JSON within the bounds, or ImportRefused saying what is wrong."""
    if len(raw) > MAX_FILE_BYTES:
        raise ImportRefused(
            f"the file is {len(raw)} bytes; an export may be at most {MAX_FILE_BYTES} bytes"
        )
    try:
        document = json.loads(raw, parse_constant=_no_constant)
    except RecursionError:
        raise ImportRefused(f"the file nests deeper than {MAX_DEPTH} levels") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise ImportRefused(
            f"the file is not JSON ({exc}); expected an Attune session export"
        ) from None
    if _depth(document) > MAX_DEPTH:
        raise ImportRefused(f"the file nests deeper than {MAX_DEPTH} levels")
    return document


def _validated(schema: type[BaseModel], data: Any, where: str) -> BaseModel:
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or 'data'}: {e['msg']}" for e in exc.errors()[:3]
        )
        raise ImportRefused(f"{where} is not what the API accepts: {problems}") from None


def _exercise(data: dict[str, Any], at: datetime) -> dict[str, Any]:
    return {
        "id": "imported",
        "occurred_at": data.get("occurred_at") or at.isoformat(),
        "count": data.get("count"),
        "weight_grams": data.get("weight_grams"),
    }


def _created_settings(data: dict[str, Any], _at: datetime) -> Any:
    settings = data.get("settings")
    if isinstance(settings, dict) and isinstance(settings.get("prior"), dict):
        # The log records where the prior came from; the request named only its source.
        settings = {**settings, "prior": settings["prior"].get("source")}
    return settings


# Each logged input, the schema its endpoint validates it with, and the body it was made of.
INPUT_SCHEMAS: dict[str, tuple[type[BaseModel], Callable[[dict, datetime], Any]]] = {
    "created": (SessionSettingsIn, _created_settings),
    "exercise_counted": (ExerciseEventIn, _exercise),
    "clinician_override": (OverrideIn, lambda data, _at: data),
    "note": (NoteIn, lambda data, _at: data),
    "survey": (SurveyIn, lambda data, _at: data),
    "scale_health": (ScaleHealthIn, lambda data, _at: data),
    "robot_status": (RobotStatusIn, lambda data, _at: data),
    "stopped": (StopIn, lambda data, _at: {"reason": data.get("reason")}),
    "aborted": (StopIn, lambda data, _at: {"reason": data.get("reason")}),
}


def check_patient(code: str, birth_year: int | None) -> None:
    """The patient as POST /api/patients would take them."""
    _validated(PatientCreate, {"code": code, "birth_year": birth_year}, "the patient")


def check_inputs(events: list[Any], input_types: tuple[str, ...]) -> None:
    """Every input entry as its endpoint would take it; before anything is replayed."""
    if len(events) > MAX_ENTRIES:
        raise ImportRefused(f"the log has {len(events)} entries; at most {MAX_ENTRIES} import")
    for event in events:
        if event.type not in input_types:
            continue
        where = f"entry {event.seq} ({event.type})"
        if event.type in DERIVED_ONLY:
            continue
        schema, body = INPUT_SCHEMAS[event.type]
        _validated(schema, body(event.data, event.at), where)


def check_survey_levels(events: list[Any], space: Space) -> None:
    """Survey answers name levels of the session's own parameters, as POST /survey checks."""
    for event in events:
        if event.type != "survey":
            continue
        try:
            space.check(event.data["preferred"])
        except (AdaptationError, KeyError) as exc:
            where = f"entry {event.seq} (survey)"
            raise ImportRefused(f"{where} is not what the API accepts: {exc}") from None

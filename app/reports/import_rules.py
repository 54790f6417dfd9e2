"""What an imported log must satisfy: the API's own schemas and rules for every input entry.

`attune session import` writes only what the API would have accepted: each logged input is
validated with the schema its entry type names (the one its endpoint reads), the settings
with SessionCreate's, survey and override levels with the session's parameter space. The
file is bounded in size and depth, and non-standard JSON (NaN, Infinity) is refused.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel, ValidationError

from app.adaptation.errors import AdaptationError
from app.adaptation.space import Space
from app.errors import Invalid
from app.patients.schemas import PatientCreate
from app.sessions.entry_types import ENTRY_TYPES

MAX_FILE_BYTES = 64 * 1024 * 1024
MAX_DEPTH = 32
MAX_ENTRIES = 200_000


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


def _problems(exc: ValidationError, where: str) -> ImportRefused:
    problems = "; ".join(
        f"{'.'.join(str(p) for p in e['loc']) or 'data'}: {e['msg']}" for e in exc.errors()[:3]
    )
    return ImportRefused(f"{where} is not what the API accepts: {problems}")


def _validated(schema: type[BaseModel], data: Any, where: str) -> BaseModel:
    try:
        return schema.model_validate(data)
    except ValidationError as exc:
        raise _problems(exc, where) from None


def check_patient(code: str, birth_year: int | None) -> None:
    """The patient as POST /api/patients would take them."""
    _validated(PatientCreate, {"code": code, "birth_year": birth_year}, "the patient")


def check_inputs(events: list[Any]) -> None:
    """Every input entry as its endpoint would take it, with the schema its entry type names
    (app/sessions/entry_types.py); before anything is replayed."""
    if len(events) > MAX_ENTRIES:
        raise ImportRefused(f"the log has {len(events)} entries; at most {MAX_ENTRIES} import")
    for event in events:
        kind = ENTRY_TYPES.get(event.type)
        if kind is None or kind.schema is None:
            continue  # not an input (replay refuses an unknown type), or nothing but its time
        try:
            kind.schema.check(event.data, event.at)
        except ValidationError as exc:
            raise _problems(exc, f"entry {event.seq} ({event.type})") from None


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

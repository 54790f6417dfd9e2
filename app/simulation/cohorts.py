"""Cohorts: distributions of simulated patients, built in or read from a JSON file.

A cohort file is ``{"name", "description", "patient": {...}, "by_personality": {...}}``.
Every field of ``patient`` is a fixed number, ``{"uniform": [lo, hi]}`` or
``{"choice": {"value": probability, ...}}``; ``preferred`` and ``sensitivity`` hold one
such field per parameter name. ``by_personality`` (optional) replaces fields for
``extrovert`` or ``introvert`` patients, the personality coming from the sampled
``extraversion``. docs/simulation.md describes every field.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError, UnknownNameError
from app.adaptation.protocol import PERSONALITIES, Protocol
from app.adaptation.space import OrdinalParameter
from app.simulation.patient import SimulatedPatient, personality_of

# field: (lowest, highest, highest is allowed)
SCALARS: dict[str, tuple[float, float, bool]] = {
    "extraversion": (0.0, 24.0, True),
    "rate": (0.0, 600.0, True),
    "fatigue": (0.0, 1.0, False),
    "distraction_drop": (0.0, 1.0, True),
    "distraction_seconds": (0.0, 3600.0, True),
    "overdispersion": (0.0, 10.0, True),
    "pencil_grams": (0.0, 1000.0, True),
}
PER_PARAMETER: dict[str, tuple[float, float, bool]] = {
    "preferred": (-math.inf, math.inf, True),
    "sensitivity": (0.0, 1.0, False),
}
FIELDS = (*SCALARS, *PER_PARAMETER)


class CohortError(AdaptationError):
    """A cohort description that cannot be used; the message names the field."""


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CohortError(f"{where}: {value!r} is not a number")
    try:
        number = float(value)
    except OverflowError:
        raise CohortError(f"{where}: {value} is too large") from None
    if not math.isfinite(number):
        raise CohortError(f"{where}: {value!r} is not a finite number")
    return number


def _choice_key(key: str, where: str) -> int | float:
    """A choice's value, written as a JSON key: "2" is the level Id 2."""
    try:
        parsed = float(key)
    except ValueError:
        raise CohortError(f"{where}: choice value {key!r} is not a number") from None
    value = _number(parsed, f"{where}: choice value")
    return int(value) if value.is_integer() else value


def _check_range(value: float, where: str, bounds: tuple[float, float, bool]) -> None:
    low, high, high_ok = bounds
    if value < low or value > high or (value == high and not high_ok):
        top = "]" if high_ok else ")"
        raise CohortError(f"{where}: {value:g} is outside [{low:g}, {high:g}{top}")


def _check_distribution(spec: Any, where: str, bounds: tuple[float, float, bool]) -> None:
    if not isinstance(spec, dict):
        _check_range(_number(spec, where), where, bounds)
        return
    if len(spec) != 1 or next(iter(spec)) not in ("uniform", "choice"):
        raise CohortError(
            f'{where}: give a number, {{"uniform": [lo, hi]}} or {{"choice": {{value: p}}}}'
        )
    kind, body = next(iter(spec.items()))
    if kind == "uniform":
        if not isinstance(body, list) or len(body) != 2:
            raise CohortError(f"{where}: uniform needs [lo, hi]")
        lo, hi = _number(body[0], where), _number(body[1], where)
        if lo > hi:
            raise CohortError(f"{where}: uniform lo {lo:g} is above hi {hi:g}")
        _check_range(lo, where, bounds)
        _check_range(hi, where, bounds)
        return
    if not isinstance(body, dict) or not body:
        raise CohortError(f"{where}: choice needs at least one value with its probability")
    total = 0.0
    for key, p in body.items():
        _check_range(_choice_key(key, where), where, bounds)
        p = _number(p, f"{where} probability of {key}")
        if p < 0:
            raise CohortError(f"{where}: probability of {key} is negative")
        total += p
    if abs(total - 1.0) > 1e-6:
        raise CohortError(f"{where}: choice probabilities add up to {total:g}, not 1")


def _check_fields(fields: Any, where: str, *, complete: bool) -> None:
    if not isinstance(fields, dict):
        raise CohortError(f"{where} must be an object of patient fields")
    unknown = sorted(set(fields) - set(FIELDS))
    if unknown:
        raise CohortError(
            f"{where}: unknown field {unknown[0]!r}; the fields are {', '.join(FIELDS)}"
        )
    missing = [f for f in FIELDS if f not in fields]
    if complete and missing:
        raise CohortError(f"{where}: missing field {missing[0]!r}")
    for name, bounds in SCALARS.items():
        if name in fields:
            _check_distribution(fields[name], f"{where}.{name}", bounds)
    for name, bounds in PER_PARAMETER.items():
        if name not in fields:
            continue
        if not isinstance(fields[name], dict) or not fields[name]:
            raise CohortError(f"{where}.{name} must map parameter names to values")
        for parameter, spec in fields[name].items():
            _check_distribution(spec, f"{where}.{name}.{parameter}", bounds)


def _draw(spec: Any, rng: np.random.Generator) -> float:
    if not isinstance(spec, dict):
        return float(spec)
    kind, body = next(iter(spec.items()))
    if kind == "uniform":
        return float(rng.uniform(body[0], body[1]))
    values = [float(k) for k in body]
    probabilities = np.array([float(p) for p in body.values()])
    return values[int(rng.choice(len(values), p=probabilities / probabilities.sum()))]


@dataclass(frozen=True)
class Cohort:
    name: str
    description: str
    patient: dict[str, Any]
    by_personality: dict[str, dict[str, Any]]
    source: str = field(default="cohort", compare=False)

    @classmethod
    def from_json(cls, data: Any, source: str = "cohort") -> Cohort:
        if not isinstance(data, dict):
            raise CohortError(f"{source}: a cohort must be a JSON object")
        unknown = sorted(set(data) - {"name", "description", "patient", "by_personality"})
        if unknown:
            raise CohortError(f"{source}: unknown field {unknown[0]!r}")
        for key in ("name", "patient"):
            if key not in data:
                raise CohortError(f"{source}: missing field {key!r}")
        if not isinstance(data["name"], str) or not data["name"].strip():
            raise CohortError(f"{source}: name must be a non-empty string")
        _check_fields(data["patient"], f"{source}: patient", complete=True)
        by_personality = data.get("by_personality", {})
        if not isinstance(by_personality, dict):
            raise CohortError(f"{source}: by_personality must be an object")
        for personality, fields in by_personality.items():
            if personality not in PERSONALITIES:
                raise CohortError(
                    f"{source}: by_personality.{personality}: not one of {', '.join(PERSONALITIES)}"
                )
            _check_fields(fields, f"{source}: by_personality.{personality}", complete=False)
            if "extraversion" in fields:
                raise CohortError(
                    f"{source}: by_personality.{personality}.extraversion: the personality "
                    "comes from extraversion, so it cannot depend on the personality"
                )
        return cls(
            name=data["name"],
            description=str(data.get("description", "")),
            patient=data["patient"],
            by_personality=by_personality,
            source=source,
        )

    def check_protocol(self, protocol: Protocol) -> None:
        """Every patient this cohort can produce has a valid preference in ``protocol``."""
        for personality in PERSONALITIES:
            overrides = self.by_personality.get(personality, {}).get("preferred", {})
            specs = {**self.patient["preferred"], **overrides}
            for parameter in protocol.space(personality).parameters:
                scope = (
                    f"by_personality.{personality}" if parameter.name in overrides else "patient"
                )
                where = f"{self.source}: {scope}.preferred.{parameter.name}"
                if parameter.name not in specs:
                    raise CohortError(
                        f"{self.source}: patient.preferred has no {parameter.name!r}, "
                        f"which protocol {protocol.name} needs"
                    )
                spec = specs[parameter.name]
                if isinstance(spec, dict) and "uniform" in spec:
                    if isinstance(parameter, OrdinalParameter):
                        raise CohortError(
                            f"{where}: a level Id cannot be uniform; give a number or a choice"
                        )
                    values = spec["uniform"]
                elif isinstance(spec, dict):
                    values = [_choice_key(k, where) for k in spec["choice"]]
                else:
                    values = [spec]
                for value in values:
                    try:
                        parameter.check(value)
                    except AdaptationError as exc:
                        problem = str(exc).removeprefix(f"{parameter.name}: ")
                        raise CohortError(
                            f"{where}: {problem} in protocol {protocol.name} ({personality}s)"
                        ) from None

    def sample(self, rng: np.random.Generator) -> SimulatedPatient:
        """Draw one patient; fields are drawn in a fixed order, so a seed fixes the patient."""
        extraversion = _draw(self.patient["extraversion"], rng)
        overrides = self.by_personality.get(personality_of(extraversion), {})
        values: dict[str, Any] = {"extraversion": extraversion}
        for name in SCALARS:
            if name != "extraversion":
                values[name] = _draw(overrides.get(name, self.patient[name]), rng)
        for name in PER_PARAMETER:
            specs = {**self.patient[name], **overrides.get(name, {})}
            values[name] = {p: _draw(specs[p], rng) for p in sorted(specs)}
        return SimulatedPatient(**values)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "patient": self.patient,
            "by_personality": self.by_personality,
        }


BUILTIN = ("tapus2008", "weak-preferences", "strong-fatigue", "mixed")


def builtin_cohort(name: str) -> Cohort:
    if name not in BUILTIN:
        raise UnknownNameError("cohort", name, list(BUILTIN))
    text = resources.files("app.simulation").joinpath(f"cohorts/{name}.json").read_text()
    return Cohort.from_json(json.loads(text), source=f"cohort {name}")


def load_cohort_file(path: str | Path) -> Cohort:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CohortError(f"cohort file {str(path)!r} does not exist") from None
    except OSError as exc:
        raise CohortError(f"cannot read cohort file {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise CohortError(f"cannot read cohort file {str(path)!r}: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise CohortError(f"cohort file {str(path)!r} is not valid JSON: {exc}") from None
    return Cohort.from_json(data, source=str(path))

"""The session as a FHIR R4B Bundle (type collection): Patient, intake, session, observations.

- Patient: pseudonymous: the clinic code as identifier, the birth year if known, no name.
- QuestionnaireResponse: the intake, with the questionnaire's answers or the EPI's scale
  scores, and the extraversion score and class.
- Procedure: the session; performedPeriod from the log's start and end.
- Observations: the exercises counted (one for the session, with ``hasMember`` pointing at
  one per closed window, each with its own period, and a component for those counted after
  the end, in no window), and the robot's adapted parameters
  (one per parameter of the behaviour it settled on).

Every resource has an id and the fullUrl ``urn:uuid:<id>``; references use those fullUrls.
No free text a clinician typed (notes, reasons) goes into the bundle.
"""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from app.intake.instruments import INSTRUMENTS
from app.reports.content import SessionContent, Window

UCUM = "http://unitsofmeasure.org"
OBSERVATION_CATEGORY = "http://terminology.hl7.org/CodeSystem/observation-category"
V3_OBSERVATION_VALUE = "http://terminology.hl7.org/CodeSystem/v3-ObservationValue"
# Attune's own code systems: there is no standard code for these measures.
PATIENT_CODE = "urn:attune:patient-code"
SESSION_ID = "urn:attune:session-id"
CODES = "urn:attune:code"
UNITS = {"m": ("m", "m"), "m/s": ("m/s", "m/s")}
# Session status -> FHIR Procedure.status (event-status).
PROCEDURE_STATUS = {
    "created": "preparation",
    "running": "in-progress",
    "paused": "on-hold",
    "aborted": "not-done",
}


def _instant(at: datetime) -> str:
    return at.isoformat()


def _period(start: datetime | None, end: datetime | None) -> dict[str, str]:
    period = {}
    if start is not None:
        period["start"] = _instant(start)
    if end is not None:
        period["end"] = _instant(end)
    return period


def _code(code: str, display: str) -> dict[str, Any]:
    return {"coding": [{"system": CODES, "code": code, "display": display}], "text": display}


def _exercises(count: int) -> dict[str, Any]:
    return {"value": count, "unit": "exercises", "system": UCUM, "code": "{exercises}"}


def procedure_status(content: SessionContent) -> str:
    """finished by its length: completed; stopped early: stopped; aborted: not-done."""
    if content.status == "finished":
        return "stopped" if content.ended_by == "stopped" else "completed"
    return PROCEDURE_STATUS[content.status]


class _Bundle:
    def __init__(self) -> None:
        self.entries: list[dict[str, Any]] = []

    def add(self, resource: dict[str, Any]) -> dict[str, str]:
        """Add a resource with a new id; returns a reference to it."""
        rid = str(uuid.uuid4())
        url = f"urn:uuid:{rid}"
        self.entries.append({"fullUrl": url, "resource": {**resource, "id": rid}})
        return {"reference": url}


def _patient(content: SessionContent) -> dict[str, Any]:
    patient: dict[str, Any] = {
        "resourceType": "Patient",
        "meta": {
            "security": [
                {"system": V3_OBSERVATION_VALUE, "code": "PSEUDED", "display": "pseudonymized"}
            ]
        },
        "identifier": [{"use": "secondary", "system": PATIENT_CODE, "value": content.patient_code}],
    }
    if content.birth_year is not None:
        patient["birthDate"] = f"{content.birth_year:04d}"
    return patient


def _questionnaire_response(content: SessionContent, patient: dict[str, str]) -> dict[str, Any]:
    intake = content.intake
    instrument = INSTRUMENTS.get(intake["instrument"])
    items: list[dict[str, Any]] = []
    if intake.get("answers") is not None:
        texts = [item.text for item in instrument.items] if instrument else []
        for number, answer in enumerate(intake["answers"], start=1):
            item: dict[str, Any] = {"linkId": str(number), "answer": [{"valueInteger": answer}]}
            if number <= len(texts):
                item["text"] = texts[number - 1]
            items.append(item)
    titles = {s.key: s.title for s in instrument.scales} if instrument else {}
    for key, value in intake["scores"].items():
        items.append(
            {
                "linkId": f"score-{key}",
                "text": f"{titles.get(key, key)} scale score",
                "answer": [{"valueInteger": value}],
            }
        )
    items += [
        {
            "linkId": "extraversion",
            "text": "Extraversion score",
            "answer": [{"valueDecimal": intake["extraversion"]}],
        },
        {
            "linkId": "threshold",
            "text": "Extraversion score from which the patient counts as an extrovert",
            "answer": [{"valueDecimal": intake["threshold"]}],
        },
        {
            "linkId": "personality",
            "text": "Personality class",
            "answer": [
                {
                    "valueCoding": {
                        "system": f"{CODES}:personality",
                        "code": intake["personality"],
                        "display": intake["personality"],
                    }
                }
            ],
        },
    ]
    for flag in intake.get("flags") or []:
        items.append(
            {
                "linkId": f"flag-{flag['code']}",
                "text": "Quality flag",
                "answer": [{"valueString": flag["message"]}],
            }
        )
    return {
        "resourceType": "QuestionnaireResponse",
        "questionnaire": f"urn:attune:instrument:{intake['instrument']}|{intake['version']}",
        "status": "completed",
        "subject": patient,
        "authored": intake["created_at"],
        "item": items,
    }


def _procedure(content: SessionContent, patient: dict[str, str]) -> dict[str, Any]:
    procedure: dict[str, Any] = {
        "resourceType": "Procedure",
        "identifier": [{"system": SESSION_ID, "value": str(content.session_id)}],
        "status": procedure_status(content),
        "code": _code(
            "robot-therapy-session",
            "Socially assistive robot exercise session "
            f"({content.protocol}, learner {content.learner})",
        ),
        "subject": patient,
    }
    period = _period(content.started_at, content.ended_at)
    if period:
        procedure["performedPeriod"] = period
    return procedure


def _observation(
    content: SessionContent,
    patient: dict[str, str],
    procedure: dict[str, str],
    code: dict[str, Any],
    **fields: Any,
) -> dict[str, Any]:
    running = content.status in ("running", "paused")
    return {
        "resourceType": "Observation",
        "status": "preliminary" if running else "final",
        "category": [
            {"coding": [{"system": OBSERVATION_CATEGORY, "code": "therapy", "display": "Therapy"}]}
        ],
        "code": code,
        "subject": patient,
        "partOf": [procedure],
        **fields,
    }


def _window(
    content: SessionContent, patient: dict[str, str], procedure: dict[str, str], w: Window
) -> dict[str, Any]:
    return _observation(
        content,
        patient,
        procedure,
        _code("exercises-in-window", "Exercises counted in one adaptation window"),
        effectivePeriod=_period(w.started_at, w.ended_at),
        valueQuantity=_exercises(w.exercises),
        component=[
            {
                "code": _code("window-index", "Window number in the session, from 0"),
                "valueInteger": w.index,
            },
            {
                "code": _code("exercise-rate", "Exercises per minute in the window"),
                "valueQuantity": {
                    "value": round(w.rate, 6),
                    "unit": "exercises/min",
                    "system": UCUM,
                    "code": "{exercises}/min",
                },
            },
        ],
    )


def _parameter(
    content: SessionContent,
    patient: dict[str, str],
    procedure: dict[str, str],
    described: dict[str, Any],
) -> dict[str, Any]:
    parameter = content.space[described["name"]]
    code = _code(f"robot-{parameter.name}", f"{parameter.title} the robot's adaptation settled on")
    fields: dict[str, Any] = {}
    if described["value"] is not None and described["unit"] in UNITS:
        unit, ucum = UNITS[described["unit"]]
        fields["valueQuantity"] = {
            "value": described["value"],
            "unit": unit,
            "system": UCUM,
            "code": ucum,
        }
    elif described["level"] is not None:
        fields["valueCodeableConcept"] = {
            "coding": [
                {
                    "system": f"{CODES}:{content.protocol}:{content.personality}:{parameter.name}",
                    "code": str(described["level"]),
                    "display": described["label"],
                }
            ],
            "text": described["label"],
        }
    else:
        fields["valueString"] = described["label"]
    if described["level"] is not None:
        fields["component"] = [
            {
                "code": _code("level", "Level Id as in the protocol's tables, from 1"),
                "valueInteger": described["level"],
            }
        ]
    return _observation(
        content,
        patient,
        procedure,
        code,
        effectivePeriod=_period(content.started_at, content.ended_at),
        **fields,
    )


def bundle(content: SessionContent, *, exported_at: datetime) -> dict[str, Any]:
    """The FHIR R4B Bundle of one session, as JSON."""
    b = _Bundle()
    patient = b.add(_patient(content))
    b.add(_questionnaire_response(content, patient))
    procedure = b.add(_procedure(content, patient))
    windows = [b.add(_window(content, patient, procedure, w)) for w in content.windows]
    total: dict[str, Any] = {
        "effectivePeriod": _period(content.started_at, content.ended_at),
        "valueQuantity": _exercises(content.exercise_total),
    }
    if windows:
        total["hasMember"] = windows
    if content.exercises_counted_late:
        # In the total but in no window: the windows' members do not add up to it.
        late = _code("exercises-counted-late", "Exercises counted after the end")
        total["component"] = [
            {"code": late, "valueQuantity": _exercises(content.exercises_counted_late)}
        ]
    if not content.ran:
        total["dataAbsentReason"] = {
            "coding": [
                {
                    "system": "http://terminology.hl7.org/CodeSystem/data-absent-reason",
                    "code": "not-performed",
                    "display": "Not Performed",
                }
            ]
        }
        del total["valueQuantity"], total["effectivePeriod"]
    b.add(
        _observation(
            content,
            patient,
            procedure,
            _code("exercises-in-session", "Exercises counted in the session"),
            **total,
        )
    )
    for described in content.settled() or []:
        b.add(_parameter(content, patient, procedure, described))
    return {
        "resourceType": "Bundle",
        "id": str(uuid.uuid4()),
        "type": "collection",
        "timestamp": _instant(exported_at),
        "entry": b.entries,
    }

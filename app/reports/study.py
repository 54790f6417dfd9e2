"""The study view's data: who took part, and each finished session's timeline, as study data."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.errors import NotFound
from app.intake.service import latest_personalities
from app.patients.models import Patient
from app.reports.privacy import shareable
from app.reports.pseudonyms import Pseudonyms
from app.reports.service import sees_every_patient
from app.sessions.models import TherapySession
from app.sessions.views import session_timeline

STUDIED = "finished"  # the study view compares sessions that ran their whole length


def _studied(reader: Clinician):
    query = select(
        TherapySession.id,
        TherapySession.patient_id,
        TherapySession.protocol,
        TherapySession.learner,
        TherapySession.personality,
        TherapySession.created_at,
    ).where(TherapySession.status == STUDIED)
    if not sees_every_patient(reader):
        query = query.where(TherapySession.clinician_id == reader.id)
    return query.order_by(TherapySession.created_at.desc(), TherapySession.id.desc())


def participants(db: Session, *, reader: Clinician, pseudonyms: Pseudonyms) -> list[dict[str, Any]]:
    """Each patient with a finished session the reader may study, with those sessions."""
    # A researcher gets the pseudonym only; a clinician or an admin the code and id too.
    by_patient: dict[int, list[dict[str, Any]]] = {}
    for row in db.execute(_studied(reader)):
        by_patient.setdefault(row.patient_id, []).append(
            {
                "id": row.id,
                "protocol": row.protocol,
                "learner": row.learner,
                "personality": row.personality,
                "created_at": row.created_at,
            }
        )
    patients = db.scalars(select(Patient).where(Patient.id.in_(list(by_patient))))
    personalities = latest_personalities(db, patient_ids=list(by_patient))
    named = not reader.is_researcher
    items = [
        {
            "pseudonym": pseudonyms.of(p.id),
            "code": p.code if named else None,
            "patient_id": p.id if named else None,
            "personality": personalities.get(p.id),
            "sessions": by_patient[p.id],
        }
        for p in patients
    ]
    return sorted(items, key=lambda i: (i["code"] or i["pseudonym"]).lower())


def patient_ids_of(
    db: Session, *, reader: Clinician, pseudonyms: Pseudonyms, names: list[str]
) -> list[int]:
    """The patients that these pseudonyms name, among those the reader may study."""
    query = select(Patient.id)
    if not sees_every_patient(reader):
        query = query.where(Patient.clinician_id == reader.id)
    known = {pseudonyms.of(patient_id): patient_id for patient_id in db.scalars(query)}
    missing = [name for name in names if name not in known]
    if missing:
        raise NotFound(f"participant {missing[0]} not found")
    return [known[name] for name in names]


def studied_session(db: Session, *, reader: Clinician, session_id: int) -> TherapySession:
    """A finished session the reader may study; any other answers as one that does not exist."""
    session = db.get(TherapySession, session_id)
    visible = session is not None and (
        sees_every_patient(reader) or session.clinician_id == reader.id
    )
    if session is None or not visible or session.status != STUDIED:
        raise NotFound(f"no finished session {session_id} to study")
    return session


def study_timeline(db: Session, *, session: TherapySession, now: datetime) -> dict[str, Any]:
    """The session's timeline as shareable exports give the log: no free text, no names."""
    timeline = session_timeline(db, session, now=now)
    marks = [{**m, "data": shareable(m["type"], m["data"])} for m in timeline["marks"]]
    return {**timeline, "marks": marks}

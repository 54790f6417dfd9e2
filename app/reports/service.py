"""Reports and exports of sessions, and the record of every export. Services never commit."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from dataclasses import dataclass
from datetime import datetime
from typing import Any
from zoneinfo import ZoneInfo

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.adaptation.protocols import PROTOCOLS, get_protocol
from app.adaptation.space import Parameter
from app.errors import NotFound
from app.intake.models import Intake
from app.patients.models import Patient
from app.patients.service import get_patient, list_patients
from app.reports import attune_version, csv_export
from app.reports.content import SessionContent, content_of, iso
from app.reports.filing import UTC_ZONE, Filing
from app.reports.formats import FORMATS, get_format
from app.reports.models import ExportRecord
from app.reports.privacy import research_document
from app.reports.pseudonyms import Pseudonyms
from app.sessions.machine import ENDED
from app.sessions.models import SessionEvent, TherapySession
from app.sessions.service import events_of, get_session, machine_of

SCHEMA_VERSION = 1
DOCUMENT_KIND = "attune-session-export"


@dataclass(frozen=True)
class Export:
    """A file to hand over: its bytes, type and (pseudonymous) name."""

    body: bytes
    media_type: str
    filename: str
    inline: bool = False
    session_ids: tuple[int, ...] = ()
    patient_ids: tuple[int, ...] = ()


# --- the session as a document -------------------------------------------------------------


def _event(event: SessionEvent) -> dict[str, Any]:
    return {
        "seq": event.seq,
        "type": event.type,
        "at": iso(event.at),
        "recorded_at": iso(event.recorded_at),
        "data": event.data,
        "idempotency_key": event.idempotency_key,
        "body_hash": event.body_hash,
    }


def _intake(intake: Intake) -> dict[str, Any]:
    return {
        "instrument": intake.instrument,
        "version": intake.version,
        "answers": intake.answers,
        "scores": intake.scores,
        "extraversion": intake.extraversion,
        "threshold": intake.threshold,
        "personality": intake.personality,
        "flags": intake.flags,
        "created_at": iso(intake.created_at),
    }


def session_document(db: Session, *, session: TherapySession, now: datetime) -> dict[str, Any]:
    """The whole session as JSON (schema_version 1): what format=json gives and import takes.

    ``events`` is the log, the truth; ``state`` is the stored machine and learner snapshot
    that replaying the log must give; ``summary`` holds the facts the reports show.
    """
    patient = db.get(Patient, session.patient_id)
    intake = db.get(Intake, session.intake_id)
    assert patient is not None and intake is not None
    events = events_of(db, session_id=session.id)
    machine = machine_of(session)
    live = session.clock == "live"
    elapsed = machine.elapsed(now.timestamp() if live else None)
    survey = next((e for e in reversed(events) if e.type == "survey"), None)
    protocol = PROTOCOLS.get(session.protocol)
    document: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "kind": DOCUMENT_KIND,
        "exported_at": iso(now),
        "attune_version": attune_version(),
        "patient": {"code": patient.code, "birth_year": patient.birth_year},
        "intake": _intake(intake),
        "session": {
            "id": session.id,
            "protocol": session.protocol,
            "protocol_title": protocol.title if protocol else None,
            "learner": session.learner,
            "clock": session.clock,
            "personality": session.personality,
            "status": session.status,
            "settings": session.settings,
            "seed": session.seed,
            "created_at": iso(session.created_at),
            "updated_at": iso(session.updated_at),
            "exercise_total": session.exercise_total,
            "last_seq": session.last_seq,
            "active_seconds": elapsed,
            "session_seconds": machine.session_seconds,
        },
        "events": [_event(e) for e in events],
        "state": session.state,
        "learner_summary": machine.engine.learner.summary(),
        "survey": None if survey is None else {**survey.data, "at": iso(survey.at)},
    }
    # Through JSON once, so the facts below are computed from exactly what the file holds.
    document = json.loads(json.dumps(document))
    document["summary"] = content_of(document).summary()
    return document


def session_content(
    db: Session, *, session: TherapySession, now: datetime, pseudonyms: Pseudonyms | None = None
) -> SessionContent:
    """The session's content; with ``pseudonyms``, as a researcher gets it (privacy.py)."""
    document = session_document(db, session=session, now=now)
    if pseudonyms is not None:
        document = research_document(document, pseudonyms.of(session.patient_id))
    return content_of(document)


def sees_every_patient(reader: Clinician | None) -> bool:
    """Whose study data a reader gets: the command line's (None), an admin's and a
    researcher's is every patient's; a clinician's their own patients'."""
    return reader is None or reader.is_admin or reader.is_researcher


# --- reports -------------------------------------------------------------------------------


def filename(content: SessionContent, format: str, zone: ZoneInfo = UTC_ZONE) -> str:
    """Patient code, session id and the clinic's date of the session: pseudonymous."""
    on = (content.started_at or content.created_at).astimezone(zone)
    return (
        f"attune-{content.patient_code}-session-{content.session_id}-{on:%Y-%m-%d}"
        f".{FORMATS[format].extension}"
    )


def session_report(
    db: Session,
    *,
    clinician: Clinician,
    session_id: int,
    format: str,
    now: datetime,
    zone: ZoneInfo = UTC_ZONE,
    site: str | None = None,
) -> Export:
    """One session in one format, if ``clinician`` may see it (NotFound otherwise).

    The readable reports show times on the clinic's clock (``zone``) and its ``site``.
    """
    export_format = get_format(format)
    session = get_session(db, clinician=clinician, session_id=session_id)
    content = session_content(db, session=session, now=now)
    owner = db.get(Clinician, session.clinician_id)
    filing = Filing(
        exported_at=now,
        zone=zone,
        clinician=None if owner is None else owner.username,
        site=site,
    )
    return Export(
        body=export_format.render(content, filing),
        media_type=export_format.media_type,
        filename=filename(content, format, zone),
        inline=export_format.inline,
        session_ids=(session.id,),
        patient_ids=(session.patient_id,),
    )


# --- study export --------------------------------------------------------------------------


def study_patients(
    db: Session, *, clinician: Clinician | None, patient_ids: list[int] | None
) -> list[Patient]:
    """The patients asked for, each one ``clinician`` may see (None: the command line, all)."""
    if clinician is not None and clinician.is_researcher:
        clinician = None  # a researcher's study data is every patient's, as the command line
    if patient_ids is None:
        if clinician is not None:
            return sorted(list_patients(db, clinician=clinician), key=lambda p: p.id)
        return list(db.scalars(select(Patient).order_by(Patient.id)))
    patients = []
    for patient_id in dict.fromkeys(patient_ids):
        if clinician is not None:
            patients.append(get_patient(db, clinician=clinician, patient_id=patient_id))
            continue
        patient = db.get(Patient, patient_id)
        if patient is None:
            raise NotFound(f"patient {patient_id} not found")
        patients.append(patient)
    return patients


@dataclass(frozen=True)
class StudyExport:
    """A study's zip to stream: what it holds is known (and recorded) before it is written."""

    filename: str
    media_type: str
    session_ids: tuple[int, ...]
    patient_ids: tuple[int, ...]
    parameters: tuple[Parameter, ...]
    exported_at: datetime
    pseudonyms: Pseudonyms | None = None  # a researcher's: each patient under a pseudonym

    def chunks(self, reading: Callable[[], AbstractContextManager[Session]]) -> Iterator[bytes]:
        """The zip's bytes, reading one session at a time through ``reading()``'s session."""
        with reading() as db:

            def contents() -> Iterator[SessionContent]:
                for session_id in self.session_ids:
                    session = db.get(TherapySession, session_id)
                    assert session is not None
                    yield session_content(
                        db, session=session, now=self.exported_at, pseudonyms=self.pseudonyms
                    )
                    db.expunge_all()  # what was loaded for that session is not kept

            yield from csv_export.study_zip(
                contents(), list(self.parameters), exported_at=self.exported_at
            )


def study_export(
    db: Session,
    *,
    clinician: Clinician | None,
    patient_ids: list[int] | None,
    now: datetime,
    pseudonyms: Pseudonyms | None = None,
) -> StudyExport:
    """Every session of the chosen patients as tidy CSVs and their data dictionary, zipped.

    Without free text: notes and a clinician's own reasons are withheld (app/reports/privacy).
    A researcher's holds only sessions that are over, each patient under a pseudonym.
    """
    research = clinician is not None and clinician.is_researcher
    if research and pseudonyms is None:
        raise ValueError("a researcher's study export needs the installation's pseudonyms")
    patients = study_patients(db, clinician=clinician, patient_ids=patient_ids)
    query = (
        select(TherapySession.id, TherapySession.protocol, TherapySession.personality)
        .where(TherapySession.patient_id.in_([p.id for p in patients]))
        .order_by(TherapySession.patient_id, TherapySession.id)
    )
    if not sees_every_patient(clinician):
        query = query.where(TherapySession.clinician_id == clinician.id)
    if research:
        query = query.where(TherapySession.status.in_(ENDED))  # not care in progress
    rows = list(db.execute(query))
    # The columns follow every session's parameters: known from the rows, before any log.
    parameters = csv_export.known_parameters(
        p
        for _, protocol, personality in rows
        for p in get_protocol(protocol).space(personality).parameters
    )
    return StudyExport(
        filename=f"attune-study-{now:%Y-%m-%d-%H%M%S}.zip",
        media_type=FORMATS["csv"].media_type,
        session_ids=tuple(session_id for session_id, _, _ in rows),
        patient_ids=tuple(p.id for p in patients),
        parameters=tuple(parameters),
        exported_at=now,
        pseudonyms=pseudonyms if research else None,
    )


# --- the record ----------------------------------------------------------------------------


def record_export(
    db: Session,
    *,
    kind: str,
    format: str,
    export: Export | StudyExport | None = None,
    clinician: Clinician | None,
    via: str,
    now: datetime,
    system_user: str | None = None,
    session_ids: tuple[int, ...] = (),
    patient_ids: tuple[int, ...] = (),
    details: dict[str, Any] | None = None,
) -> ExportRecord:
    """Write down who took (or brought) what, and when; in the caller's transaction."""
    record = ExportRecord(
        created_at=now,
        clinician_id=None if clinician is None else clinician.id,
        via=via,
        system_user=system_user,
        kind=kind,
        format=format,
        session_ids=list(export.session_ids if export else session_ids),
        patient_ids=list(export.patient_ids if export else patient_ids),
        details={**({"filename": export.filename} if export else {}), **(details or {})},
    )
    db.add(record)
    db.flush()
    return record


def list_exports(db: Session, *, clinician: Clinician, limit: int = 200) -> list[ExportRecord]:
    """The newest export records: an admin sees everyone's, a clinician their own."""
    query = select(ExportRecord).order_by(ExportRecord.id.desc()).limit(limit)
    if not clinician.is_admin:
        query = query.where(ExportRecord.clinician_id == clinician.id)
    return list(db.scalars(query))

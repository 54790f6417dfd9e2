"""`attune session import`: recreate an exported session, all or nothing, on this server.

The file's log is replayed through a fresh session machine and must give every entry and
the stored state in the file exactly, before anything is stored. Then, in the caller's one
transaction: the patient (found by code, or made), the intake, the session under a new id
with new device tokens (never shown: an imported session takes no device), and its log.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Any

from pydantic import ValidationError
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.adaptation.errors import AdaptationError
from app.errors import Conflict
from app.intake.instruments import IntakeError, score_intake
from app.intake.models import Intake
from app.patients.models import Patient
from app.patients.service import create_patient
from app.reports import import_rules
from app.reports.import_rules import ImportRefused
from app.reports.schemas import SessionExportIn
from app.reports.service import DOCUMENT_KIND, SCHEMA_VERSION
from app.sessions.entry_types import INPUTS
from app.sessions.machine import Entry, SessionMachine
from app.sessions.models import SessionEvent, TherapySession
from app.sessions.service import (
    Logged,
    append_log,
    as_json,
    open_session,
    replay_mismatches,
    verify,
)


@dataclass(frozen=True)
class Imported:
    session: TherapySession
    patient: Patient
    new_patient: bool
    new_intake: bool
    source_session_id: int
    exported_at: datetime | None
    entries: int


def read_document(raw: bytes | str) -> dict[str, Any]:
    """The file as a session export, or ImportRefused saying what it is not."""
    document = import_rules.parse(raw)
    if not isinstance(document, dict) or document.get("kind") != DOCUMENT_KIND:
        raise ImportRefused(
            f'this is not an Attune session export: it has no "kind": "{DOCUMENT_KIND}" '
            "(make one with GET /api/sessions/{id}/report?format=json)"
        )
    version = document.get("schema_version")
    if version != SCHEMA_VERSION:
        raise ImportRefused(
            f"the export has schema_version {version!r}; this Attune reads schema_version "
            f"{SCHEMA_VERSION} only"
        )
    return document


def _checked(document: dict[str, Any]) -> SessionExportIn:
    try:
        return SessionExportIn.model_validate(document)
    except ValidationError as exc:
        problems = [
            f"{'.'.join(str(p) for p in error['loc'])}: {error['msg']}"
            for error in exc.errors()[:5]
        ]
        raise ImportRefused("the export is damaged: " + "; ".join(problems)) from None


def _check_intake(export: SessionExportIn) -> None:
    intake = export.intake
    try:
        result = score_intake(
            intake.instrument,
            scores=None if intake.answers is not None else intake.scores,
            answers=intake.answers,
            threshold=intake.threshold,
        )
    except IntakeError as exc:
        raise ImportRefused(f"the export's intake does not score: {exc}") from None
    if (result.personality, result.extraversion) != (intake.personality, intake.extraversion):
        raise ImportRefused(
            f"the export's intake scores as {result.personality} ({result.extraversion:g}), "
            f"but the file says {intake.personality} ({intake.extraversion:g})"
        )


def _log(export: SessionExportIn) -> list[Entry]:
    seqs = [e.seq for e in export.events]
    if seqs != list(range(1, len(seqs) + 1)):
        raise ImportRefused("the export's log is not numbered 1, 2, 3, ... without gaps")
    if export.session.last_seq != len(seqs):
        raise ImportRefused(
            f"the export's session says {export.session.last_seq} log entries, the log has "
            f"{len(seqs)}"
        )
    return [Entry(e.type, e.at, e.data) for e in export.events]


def check_replay(export: SessionExportIn) -> SessionMachine:
    """Replay the file's log; it must give every logged entry and the file's state exactly."""
    log = _log(export)
    try:
        machine, mismatches = replay_mismatches(log, export.state, kept="the state in the file")
    except (AdaptationError, KeyError, TypeError, ValueError) as exc:
        raise ImportRefused(f"the export's log does not replay: {exc!s}") from None
    session = export.session
    if (machine.status, machine.exercise_total) != (session.status, session.exercise_total):
        mismatches.append(
            f"the file says {session.status} with {session.exercise_total} exercises, the "
            f"replay gives {machine.status} with {machine.exercise_total}"
        )
    created = log[0].data
    if (created.get("protocol"), created.get("learner"), created.get("personality")) != (
        session.protocol,
        session.learner,
        session.personality,
    ) or created.get("personality") != export.intake.personality:
        mismatches.append("the session's protocol, learner or personality differ from its log")
    if mismatches:
        raise ImportRefused(
            "the export's log does not replay to the state it includes: "
            + "; ".join(mismatches[:5])
        )
    return machine


def _patient(db: Session, export: SessionExportIn, clinician: Clinician) -> tuple[Patient, bool]:
    code = export.patient.code
    found = db.scalar(select(Patient).where(func.lower(Patient.code) == code.lower()))
    if found is None:
        patient = create_patient(
            db, clinician=clinician, code=code, birth_year=export.patient.birth_year
        )
        return patient, True
    if not (clinician.is_admin or found.clinician_id == clinician.id):
        raise Conflict(
            f"patient {found.code} on this server is another clinician's patient; import as "
            "that clinician or as an admin (--clinician)"
        )
    return found, False


def _intake(
    db: Session, export: SessionExportIn, patient: Patient, clinician: Clinician
) -> tuple[Intake, bool]:
    given = export.intake
    for intake in db.scalars(select(Intake).where(Intake.patient_id == patient.id)):
        same = (
            intake.instrument,
            intake.version,
            as_json(intake.scores),
            intake.answers,
            intake.created_at,
        ) == (
            given.instrument,
            given.version,
            as_json(given.scores),
            given.answers,
            given.created_at,
        )
        if same:
            return intake, False
    intake = Intake(
        patient_id=patient.id,
        clinician_id=clinician.id,
        instrument=given.instrument,
        version=given.version,
        answers=given.answers,
        scores=given.scores,
        extraversion=given.extraversion,
        threshold=given.threshold,
        personality=given.personality,
        flags=given.flags,
        created_at=given.created_at,
    )
    db.add(intake)
    db.flush()
    return intake, True


def _already_imported(db: Session, patient: Patient, export: SessionExportIn) -> int | None:
    """A session of this patient with the same first entry: the same session, imported before."""
    first = export.events[0]
    candidates = db.scalars(
        select(TherapySession).where(
            TherapySession.patient_id == patient.id,
            TherapySession.seed == export.session.seed,
            TherapySession.created_at == export.session.created_at,
        )
    )
    for candidate in candidates:
        event = db.scalar(
            select(SessionEvent).where(
                SessionEvent.session_id == candidate.id, SessionEvent.seq == 1
            )
        )
        if event is not None and event.at == first.at:
            return candidate.id
    return None


def import_session(
    db: Session, *, document: dict[str, Any], clinician: Clinician, now: datetime
) -> Imported:
    """Recreate an exported session for ``clinician``; refuses (storing nothing) what does
    not replay exactly. The caller's transaction holds it all: commit, or roll back."""
    export = _checked(document)
    import_rules.check_patient(export.patient.code, export.patient.birth_year)
    import_rules.check_inputs(export.events)
    _check_intake(export)
    machine = check_replay(export)
    import_rules.check_survey_levels(export.events, machine.engine.space)
    if export.session.clock == "live" and not machine.ended:
        raise ImportRefused(
            f"the session is {machine.status}: a live session can be imported once it has "
            "ended (finished or aborted), or this server's clock would move it on"
        )
    patient, new_patient = _patient(db, export, clinician)
    previous = _already_imported(db, patient, export)
    if previous is not None:
        raise Conflict(
            f"this session is already here as session {previous} of patient {patient.code}"
        )
    intake, new_intake = _intake(db, export, patient, clinician)
    given = export.session
    logged = []
    for event in export.events:
        data = event.data
        if event.type == "created":
            # The ids in the first entry name rows of this database, not the exporting one's.
            data = {**data, "patient_id": patient.id, "intake_id": intake.id}
        # Keys are kept, so that a device's retry of an old event is still a duplicate.
        keyed = event.type in INPUTS
        logged.append(
            Logged(
                Entry(event.type, event.at, data),
                event.recorded_at or now,
                event.idempotency_key if keyed else None,
                event.body_hash if keyed else None,
            )
        )
    # New device tokens, never shown: an imported session takes no device.
    created = logged[0].entry.data
    session = open_session(
        db, patient=patient, intake=intake, machine=machine, created=created, now=given.created_at
    ).session
    append_log(db, session, machine, logged, now=given.updated_at)
    verdict = verify(db, session=session)
    if not verdict["consistent"]:  # checked before storing; this would be a bug here
        raise ImportRefused(
            "the stored session does not replay: " + "; ".join(verdict["mismatches"])
        )
    return Imported(
        session=session,
        patient=patient,
        new_patient=new_patient,
        new_intake=new_intake,
        source_session_id=given.id,
        exported_at=export.exported_at,
        entries=len(export.events),
    )

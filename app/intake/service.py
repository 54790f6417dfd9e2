"""Personality intakes: score an instrument's answers or scale scores and keep the result."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.db import utcnow
from app.intake.instruments import EPI, score_intake
from app.intake.models import Intake
from app.patients.service import get_patient

NEWEST_FIRST = (Intake.created_at.desc(), Intake.id.desc())


def record_intake(
    db: Session,
    *,
    clinician: Clinician,
    patient_id: int,
    instrument: str,
    epi_threshold: float,
    scores: Mapping[str, Any] | None = None,
    answers: Sequence[int] | None = None,
    threshold: float | None = None,
) -> Intake:
    """Score an intake for a patient ``clinician`` may see and store it; IntakeError if invalid."""
    patient = get_patient(db, clinician=clinician, patient_id=patient_id)
    # The clinic's EPI cut-off is a setting; the questionnaires default to their scale midpoint.
    if threshold is None and instrument == EPI.name:
        threshold = epi_threshold
    # Scored before anything is added, so an invalid intake leaves nothing to roll back.
    result = score_intake(instrument, scores=scores, answers=answers, threshold=threshold)
    intake = Intake(
        patient_id=patient.id,
        clinician_id=clinician.id,
        instrument=result.instrument,
        version=result.version,
        answers=result.answers,
        scores=result.scores,
        extraversion=result.extraversion,
        threshold=result.threshold,
        personality=result.personality,
        flags=result.flags,
        created_at=utcnow(),
    )
    db.add(intake)
    db.flush()
    return intake


def list_intakes(db: Session, *, clinician: Clinician, patient_id: int) -> list[Intake]:
    """A patient's intakes, newest first, if ``clinician`` may see the patient."""
    patient = get_patient(db, clinician=clinician, patient_id=patient_id)
    return list(
        db.scalars(select(Intake).where(Intake.patient_id == patient.id).order_by(*NEWEST_FIRST))
    )


def latest_intake(db: Session, *, patient_id: int) -> Intake | None:
    """The patient's newest intake (by created_at, then id), or None; not scoped to a clinician."""
    query = select(Intake).where(Intake.patient_id == patient_id).order_by(*NEWEST_FIRST).limit(1)
    return db.scalar(query)


def latest_personalities(db: Session, *, patient_ids: Iterable[int]) -> dict[int, str]:
    """Each patient's personality from their newest intake, in one query; absent if none."""
    ids = list(patient_ids)
    if not ids:
        return {}
    rank = func.row_number().over(partition_by=Intake.patient_id, order_by=NEWEST_FIRST)
    ranked = (
        select(Intake.patient_id, Intake.personality, rank.label("rank"))
        .where(Intake.patient_id.in_(ids))
        .subquery()
    )
    rows = db.execute(select(ranked.c.patient_id, ranked.c.personality).where(ranked.c.rank == 1))
    return {patient_id: personality for patient_id, personality in rows}

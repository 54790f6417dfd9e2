"""Personality intake: the instruments to show, and each patient's scored intakes."""

from __future__ import annotations

from fastapi import APIRouter, status

from app.accounts.auth import ClinicianOnly
from app.api.deps import DbSession, SettingsDep, UnitOfWorkRoute
from app.intake import service
from app.intake.auth import InstrumentReader, IntakePatient
from app.intake.instruments import INSTRUMENTS
from app.intake.schemas import InstrumentRead, IntakeCreate, IntakeRead

router = APIRouter(tags=["intake"], route_class=UnitOfWorkRoute)

UNAUTHORIZED = {401: {"description": "not signed in, or the token is wrong or expired"}}
NOT_FOUND = {
    403: {"description": "a researcher's account: intakes are for clinicians"},
    404: {"description": "no such patient, or not yours"},
}


@router.get(
    "/instruments",
    summary="List the personality instruments",
    description=(
        "Every instrument an intake can use, with what a UI needs to show it: the items and "
        "their answers for a questionnaire, the scales to type in for the EPI, the "
        "instructions, the citation and the caveats."
    ),
    responses=UNAUTHORIZED,
)
def list_instruments(_account: InstrumentReader) -> list[InstrumentRead]:
    return [InstrumentRead.model_validate(i.to_json()) for i in INSTRUMENTS.values()]


@router.post(
    "/patients/{patient_id}/intake",
    status_code=status.HTTP_201_CREATED,
    summary="Record a personality intake",
    description=(
        "Scores an intake and stores it for the patient: `scores` (E, N, L) for the EPI, or "
        "`answers` to a questionnaire's items. The patient is an extrovert when the "
        "extraversion score is at or above `threshold` (default: the server's EPI setting, or "
        "the questionnaire's scale midpoint). The newest intake sets the patient's personality. "
        "Invalid answers or scores are a 422 that says which one is wrong; nothing is stored."
    ),
    responses={
        **UNAUTHORIZED,
        **NOT_FOUND,
        422: {"description": "the answers, scores or threshold are invalid"},
    },
)
def record_intake(
    patient: IntakePatient,
    body: IntakeCreate,
    clinician: ClinicianOnly,
    db: DbSession,
    settings: SettingsDep,
) -> IntakeRead:
    intake = service.record_intake(
        db,
        clinician=clinician,
        patient_id=patient.id,
        instrument=body.instrument,
        scores=body.scores,
        answers=body.answers,
        threshold=body.threshold,
        epi_threshold=settings.epi_extraversion_threshold,
    )
    return IntakeRead.model_validate(intake)


@router.get(
    "/patients/{patient_id}/intakes",
    summary="List a patient's intakes",
    description="The patient's intakes, newest first; the first one sets their personality.",
    responses={**UNAUTHORIZED, **NOT_FOUND},
)
def list_intakes(
    patient: IntakePatient, clinician: ClinicianOnly, db: DbSession
) -> list[IntakeRead]:
    intakes = service.list_intakes(db, clinician=clinician, patient_id=patient.id)
    return [IntakeRead.model_validate(i) for i in intakes]

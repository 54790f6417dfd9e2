"""Patients: registered by a pseudonymous clinic code, visible to their clinician and admins."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request, status

from app.api.deps import DbSession, UnitOfWorkRoute
from app.audit.web import record_access
from app.intake import service as intakes
from app.patients import service
from app.patients.auth import OwnPatient, PatientKeeper
from app.patients.models import Patient
from app.patients.schemas import PatientCreate, PatientRead

router = APIRouter(tags=["patients"], route_class=UnitOfWorkRoute)

UNAUTHORIZED = {
    401: {"description": "not signed in, or the token is wrong or expired"},
    403: {"description": "a researcher's account: patients are for clinicians"},
}


def _read(patient: Patient, personality: str | None) -> PatientRead:
    return PatientRead(
        id=patient.id,
        code=patient.code,
        birth_year=patient.birth_year,
        clinician_id=patient.clinician_id,
        created_at=patient.created_at,
        personality=personality,
    )


@router.post(
    "/patients",
    status_code=status.HTTP_201_CREATED,
    summary="Register a patient",
    description=(
        "Registers a patient under the signed-in clinician by a pseudonymous clinic code and "
        "an optional birth year; Attune never stores a name. A code already in use (ignoring "
        "case) is a 409."
    ),
    responses={**UNAUTHORIZED, 409: {"description": "the code is taken"}},
)
def create_patient(body: PatientCreate, clinician: PatientKeeper, db: DbSession) -> PatientRead:
    patient = service.create_patient(
        db, clinician=clinician, code=body.code, birth_year=body.birth_year
    )
    return _read(patient, None)


@router.get(
    "/patients",
    summary="List patients",
    description=(
        "The signed-in clinician's patients (an admin sees everyone's), newest first, each "
        "with the personality of their latest intake. `search` keeps those whose code "
        "contains it, ignoring case."
    ),
    responses=UNAUTHORIZED,
)
def list_patients(
    clinician: PatientKeeper,
    db: DbSession,
    search: Annotated[
        str | None,
        Query(max_length=32, description="part of a patient code, matched ignoring case"),
    ] = None,
) -> list[PatientRead]:
    patients = service.list_patients(db, clinician=clinician, search=search)
    personalities = intakes.latest_personalities(db, patient_ids=[p.id for p in patients])
    return [_read(p, personalities.get(p.id)) for p in patients]


@router.get(
    "/patients/{patient_id}",
    summary="Get a patient",
    description=(
        "One patient with the personality of their latest intake. Another clinician's "
        "patient is a 404, exactly like one that does not exist; an admin sees any."
    ),
    responses={**UNAUTHORIZED, 404: {"description": "no such patient, or not yours"}},
)
def get_patient(
    patient: OwnPatient, clinician: PatientKeeper, request: Request, db: DbSession
) -> PatientRead:
    latest = intakes.latest_intake(db, patient_id=patient.id)
    record_access(
        request, actor=clinician.username, action="patient.read", target=f"patient:{patient.id}"
    )
    return _read(patient, latest.personality if latest else None)

"""Patients, scoped to the clinician who registered them (an admin sees everyone's)."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.db import utcnow
from app.errors import Conflict, Invalid, NotFound
from app.patients.models import Patient


def _code_taken(code: str) -> Conflict:
    return Conflict(f"patient code {code!r} is taken; choose another code")


def create_patient(
    db: Session, *, clinician: Clinician, code: str, birth_year: int | None = None
) -> Patient:
    """Register a patient for ``clinician``; a code already in use, in any case, is a conflict."""
    # Codes that differ only in case are refused too: on a paper form they are the same patient.
    taken = db.scalar(select(Patient.id).where(func.lower(Patient.code) == code.lower()))
    if taken is not None:
        raise _code_taken(code)
    patient = Patient(
        code=code, birth_year=birth_year, clinician_id=clinician.id, created_at=utcnow()
    )
    db.add(patient)
    try:
        db.flush()
    except IntegrityError:
        # Another request registered the same code between the check above and this insert.
        raise _code_taken(code) from None
    return patient


def get_patient(db: Session, *, clinician: Clinician, patient_id: int) -> Patient:
    """The patient, if ``clinician`` may see them; otherwise NotFound, never a hint they exist."""
    patient = db.get(Patient, patient_id)
    if patient is None or not (clinician.is_admin or patient.clinician_id == clinician.id):
        raise NotFound(f"patient {patient_id} not found")
    return patient


def list_patients(db: Session, *, clinician: Clinician, search: str | None = None) -> list[Patient]:
    """The patients ``clinician`` may see, newest first; ``search`` filters codes, ignoring case."""
    query = select(Patient).order_by(Patient.created_at.desc(), Patient.id.desc())
    if not clinician.is_admin:
        query = query.where(Patient.clinician_id == clinician.id)
    search = (search or "").strip()
    if "\x00" in search:
        raise Invalid("search must not contain a NUL byte")
    if search:
        # autoescape: '_' is allowed in codes and must not act as a LIKE wildcard.
        query = query.where(func.lower(Patient.code).contains(search.lower(), autoescape=True))
    return list(db.scalars(query))

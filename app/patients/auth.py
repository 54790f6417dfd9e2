"""Who may use the patients routes: clinicians and admins; a patient only by its clinician."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends

from app.accounts.auth import ClinicianOnly
from app.api.deps import DbSession
from app.api.ids import id_in_path
from app.patients import service
from app.patients.models import Patient

PatientId = id_in_path("patient")

# Registering and listing patients: any clinician (the list is their own; an admin's is all).
PatientKeeper = ClinicianOnly


def own_patient(patient_id: PatientId, clinician: ClinicianOnly, db: DbSession) -> Patient:
    """The patient, if the clinician is theirs or an admin: otherwise a 404, as for none."""
    return service.get_patient(db, clinician=clinician, patient_id=patient_id)


OwnPatient = Annotated[Patient, Depends(own_patient)]

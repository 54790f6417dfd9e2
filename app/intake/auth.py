"""Who may use the intake routes: a patient's intakes are their clinician's (and admins')."""

from __future__ import annotations

from app.accounts.auth import SignedIn
from app.patients.auth import OwnPatient

# The instruments' items and instructions: reference data, no patient's.
InstrumentReader = SignedIn
# Recording and reading a patient's intakes: their clinician or an admin; 404 for others.
IntakePatient = OwnPatient

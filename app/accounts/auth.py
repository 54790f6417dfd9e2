"""The role checks every domain's auth.py builds on, and who may use the accounts routes."""

# A role is refused with a 403 before any id is read, so the answer never depends on whether
# a patient or session exists; whose one is is each domain's ownership dependency (a 404 for
# another clinician's, as for a missing one). The table: docs/security.md, "who may do what".

from __future__ import annotations

from typing import Annotated

from fastapi import Depends

from app.accounts.models import Clinician
from app.accounts.service import require_admin
from app.api.deps import CurrentClinician
from app.errors import Forbidden


def anyone() -> None:
    """No sign-in needed: sign-in itself, the clock, the health check."""


Anyone = Depends(anyone)


def signed_in(account: CurrentClinician) -> Clinician:
    """Any account: who is signed in, signing out, reference data that holds no patient's."""
    return account


SignedIn = Annotated[Clinician, Depends(signed_in)]


def clinician_only(account: CurrentClinician) -> Clinician:
    """A clinician or an admin: the roles that care for patients (a researcher is refused)."""
    if account.is_researcher:
        raise Forbidden(
            "a researcher sees the pseudonymous study data only (the study view and its "
            "export); this needs a clinician's account"
        )
    return account


ClinicianOnly = Annotated[Clinician, Depends(clinician_only)]


def admin_only(to: str):
    """A dependency that lets only an admin through, naming what only an admin can do."""

    def check(account: CurrentClinician) -> Clinician:
        require_admin(account, to=to)
        return account

    return check


AccountCreator = Annotated[Clinician, Depends(admin_only("create clinicians"))]
AccountLister = Annotated[Clinician, Depends(admin_only("list clinicians"))]

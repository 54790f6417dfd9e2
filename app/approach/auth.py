"""Who may use the approach routes: clinicians and admins; a patient's plan is their own."""

from __future__ import annotations

from typing import Any

from app.accounts.auth import ClinicianOnly
from app.accounts.models import Clinician

# Experiments run on the clinic's server and plans use a patient's distance: not a
# researcher's (study data only). A patient's distance is their clinician's (404 otherwise).
ApproachUser = ClinicianOnly


def visible(run: dict[str, Any], clinician: Clinician) -> bool:
    """Experiments are every clinician's; a patient's plan is their clinician's (and admins')."""
    return not run.get("patient") or clinician.is_admin or run["clinician_id"] == clinician.id

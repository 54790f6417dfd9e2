"""A patient's approach: the interaction distance their sessions settled on as the radii."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.patients.service import get_patient
from app.sessions.models import TherapySession
from app.sessions.service import machine_of

# The paper's field is 150 x 150 units with r_u = 10, r_T = 20. One unit is 5 cm here: a
# 7.5 m room, the robot at 0.15 m/s (Tapus 2008's speeds are 0.1-0.3 m/s), and the target
# ring 10 units = 0.5 m wide, one step of Tapus's interaction distance (Table I).
METRES_PER_UNIT = 0.05
TARGET_RING_M = 0.5


def settled_distance(db: Session, *, clinician: Clinician, patient_id: int) -> dict[str, Any]:
    """The interaction distance of the newest finished session of the patient, if any."""
    patient = get_patient(db, clinician=clinician, patient_id=patient_id)
    sessions = db.scalars(
        select(TherapySession)
        .where(TherapySession.patient_id == patient.id, TherapySession.status == "finished")
        .order_by(TherapySession.id.desc())
    )
    for session in sessions:
        machine = machine_of(session)
        for parameter in machine.engine.space.describe(machine.current_behaviour()):
            if parameter["name"] == "distance" and parameter["value"] is not None:
                return {
                    "patient_id": patient.id,
                    "patient_code": patient.code,
                    "session_id": session.id,
                    "protocol": session.protocol,
                    "distance_m": float(parameter["value"]),
                    **radii_for(float(parameter["value"])),
                }
    return {"patient_id": patient.id, "patient_code": patient.code, "session_id": None}


def radii_for(distance_m: float) -> dict[str, Any]:
    """Closer than the patient's distance is their personal space; the target ring lies beyond."""
    uncomfortable = distance_m / METRES_PER_UNIT
    return {
        "metres_per_unit": METRES_PER_UNIT,
        "radii": {
            "uncomfortable_radius": round(uncomfortable, 6),
            "target_radius": round(uncomfortable + TARGET_RING_M / METRES_PER_UNIT, 6),
        },
    }

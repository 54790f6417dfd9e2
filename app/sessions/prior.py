"""Where a new session's learner starts from: the patient's last session, the clinic, or nothing.

``settings.prior`` is ``"patient"`` (the patient's latest finished session with the same
protocol, personality and learner), ``"population"`` (other patients' latest finished
sessions with the same protocol, personality and learner, across the clinic, as an
aggregate) or ``"none"``. Left out, it is ``"patient"`` where such a session exists, else
``"population"`` once ``POPULATION_DEFAULT`` other patients have one, else ``"none"``.

Privacy: a population prior is an aggregate (a fit) over at least ``POPULATION_MINIMUM``
patients' posteriors, shrunk towards the uniform (``app/adaptation/prior.py``); the session records
only how many patients it came from, never their sessions, ids or clinicians.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.adaptation.engine import Engine
from app.adaptation.learners import LEARNERS, learner_class
from app.adaptation.protocols import get_protocol
from app.adaptation.space import Space
from app.errors import Conflict, Invalid
from app.intake.service import latest_intake
from app.patients.service import get_patient
from app.sessions.models import TherapySession

# Fewer patients than this could let one patient's preferences be read off the aggregate.
POPULATION_MINIMUM = 5
# By default only from 20 patients on: the mean of 20 posteriors gives each preferred
# style's share within about 0.1 (binomial sd of 0.3 over 20), and the shrinkage towards
# the uniform (5 pseudo-patients) keeps 80 % of it.
POPULATION_DEFAULT = 20
NO_PRIOR = {"source": "none", "sessions": [], "patients": 0}


class Unavailable(Invalid):
    """A prior asked for that does not exist: the API's message, and the clinician's ``why``."""

    def __init__(self, message: str, why: str) -> None:
        super().__init__(message)
        self.why = why


def carries_prior(learner: str) -> bool:
    """Whether a finished session of this learner can start the next one (a known learner)."""
    cls = LEARNERS.get(learner)
    return cls is not None and cls.carries_prior


def _finished(db: Session, *, protocol: str, personality: str, learner: str):
    return (
        select(TherapySession)
        .where(
            TherapySession.status == "finished",
            TherapySession.protocol == protocol,
            TherapySession.personality == personality,
            TherapySession.learner == learner,
        )
        .order_by(TherapySession.id.desc())
    )


def _learnt(session: TherapySession) -> dict[str, Any]:
    return Engine.from_json(session.state["engine"]).learner.learnt()


def _population(db: Session, query, patient_id: int) -> list[TherapySession]:
    """The latest finished session of every other patient: each patient counts once."""
    latest: dict[int, TherapySession] = {}
    for session in db.scalars(query.where(TherapySession.patient_id != patient_id)):
        latest.setdefault(session.patient_id, session)
    return list(latest.values())


def choose_prior(
    db: Session,
    *,
    patient_id: int,
    protocol: str,
    personality: str,
    learner: str,
    space: Space,
    requested: str | None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The learner options a prior gives, and the record of where it came from."""
    cls = learner_class(learner)
    if not cls.carries_prior:
        if requested in ("patient", "population"):
            why = f"the {learner} learner learns nothing to start from"
            raise Unavailable(f"settings.prior {requested!r}: {why}", why)
        return {}, NO_PRIOR
    if requested == "none":
        return {}, NO_PRIOR
    query = _finished(db, protocol=protocol, personality=personality, learner=learner)
    last = db.scalars(query.where(TherapySession.patient_id == patient_id).limit(1)).first()
    if requested == "patient" or (requested is None and last is not None):
        if last is None:
            why = (
                f"the patient has no finished {learner} session with protocol {protocol} "
                f"as an {personality}"
            )
            raise Unavailable(
                f"settings.prior 'patient': {why}; choose 'population' or 'none'", why
            )
        before = last.settings.get("prior") or NO_PRIOR
        chain = [*before["sessions"], last.id] if before["source"] == "patient" else [last.id]
        record = {"source": "patient", "sessions": chain, "patients": 1}
        return cls.patient_options(space, _learnt(last)), record
    others = _population(db, query, patient_id)
    needed = POPULATION_MINIMUM if requested == "population" else POPULATION_DEFAULT
    if len(others) < needed:
        if requested is None:
            return {}, NO_PRIOR
        why = (
            f"needs finished {learner} sessions with protocol {protocol} of at least "
            f"{POPULATION_MINIMUM} other {personality} patients; the clinic has {len(others)}"
        )
        raise Unavailable(f"settings.prior 'population' {why}", why)
    options = cls.population_options(space, [_learnt(s) for s in others])
    return options, {"source": "population", "sessions": [], "patients": len(others)}


def prior_of(settings: dict[str, Any]) -> dict[str, Any]:
    """The prior a session started from, as ``GET /api/sessions/{id}`` shows it."""
    return settings.get("prior") or NO_PRIOR


def priors(
    db: Session, *, clinician: Clinician, patient_id: int, protocol: str, learner: str
) -> dict[str, Any]:
    """What a new session of one of the clinician's patients could start from, or why not."""
    patient = get_patient(db, clinician=clinician, patient_id=patient_id)
    intake = latest_intake(db, patient_id=patient.id)
    if intake is None:
        raise Conflict(f"patient {patient.code} has no personality intake yet")
    learner_class(learner)
    space = get_protocol(protocol).space(intake.personality)
    where = {
        "patient_id": patient.id,
        "protocol": protocol,
        "personality": intake.personality,
        "learner": learner,
        "space": space,
    }
    choices: dict[str, Any] = {}
    for source in ("patient", "population"):
        try:
            _, record = choose_prior(db, **where, requested=source)
            choices[source] = {"available": True, **record, "why": None}
        except Unavailable as exc:
            # Said for a clinician, who chooses with the page's radios: not the API's wording.
            choices[source] = {"available": False, "why": exc.why}
    return {"default": choose_prior(db, **where, requested=None)[1], **choices}


def describe_prior(record: dict[str, Any]) -> str:
    """Where a session's learner started from, in words (reports, the live page's twin)."""
    if record["source"] == "patient":
        many = "s" if len(record["sessions"]) > 1 else ""
        return f"this patient's session{many} {', '.join(map(str, record['sessions']))}"
    if record["source"] == "population":
        return f"the clinic's {record['patients']} other patients (an aggregate)"
    return "nothing (a fresh start)"

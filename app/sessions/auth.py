"""Who may reach a session: its clinician (or an admin), or a device holding its own token.

A researcher reaches no session here: study data is read through app/reports/auth.py.
Every refusal of a device token answers alike, whether the session exists or not
(service.session_for_device): a token tells no one which session ids exist.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from app.accounts.auth import ClinicianOnly, SignedIn
from app.accounts.models import Clinician
from app.api.deps import DbSession, current_clinician, sign_in_token
from app.api.ids import MAX_ID, id_in_path
from app.api.unit_of_work import InEndpointThread
from app.db import utcnow
from app.errors import DomainError
from app.sessions import service, tokens
from app.sessions.models import TherapySession

device_bearer = HTTPBearer(
    auto_error=False, description="the session's scale, robot or motion-capture token"
)
DeviceToken = Annotated[HTTPAuthorizationCredentials | None, Depends(device_bearer)]
SessionId = id_in_path("session")

# Reference data (entry types, protocols, learners): any account, no patient's data in it.
ReferenceReader = SignedIn
# Creating, listing and controlling sessions: clinicians and admins; a session that is not
# the clinician's answers 404 (service.get_session), exactly as one that does not exist.
SessionClinician = ClinicianOnly


def _token(credentials: HTTPAuthorizationCredentials | None) -> str | None:
    return credentials.credentials if credentials else None


def _device_session(device: str):
    """The session, locked for this request, that the ``device`` token belongs to."""

    # Looked up (and locked) in the endpoint's thread: devices post many small writes.
    async def dependency(
        session_id: SessionId, credentials: DeviceToken, db: DbSession
    ) -> InEndpointThread:
        token = _token(credentials)
        return InEndpointThread(
            lambda: service.session_for_device(
                db, session_id=session_id, token=token, device=device, lock=True
            )
        )

    return dependency


def plain_device_request(request: Request) -> tuple[int, str] | None:
    """The session id and bearer token of a plainly well-formed device request, else None.

    What the device routes' dependencies read (SessionId, DeviceToken), read directly for a
    route's lean path (unit_of_work.lean_path): anything less plain goes their way."""
    raw = request.path_params.get("session_id", "")
    scheme, _, token = request.headers.get("authorization", "").partition(" ")
    if not (raw.isascii() and raw.isdigit()) or scheme != "Bearer" or not token:
        return None
    session_id = int(raw)
    if not 1 <= session_id <= MAX_ID or token != token.strip():
        return None
    return session_id, token


ScaleSession = Annotated[TherapySession, Depends(_device_session("scale"))]
MocapSession = Annotated[TherapySession, Depends(_device_session("mocap"))]
RobotSession = Annotated[TherapySession, Depends(_device_session("robot"))]


def mocap_held_reader(
    session_id: SessionId, credentials: DeviceToken, db: DbSession
) -> TherapySession:
    """The session by its mocap token, to read its held frames' fate: also for a while after
    its end (sessions/tokens.py HELD_DECISIONS_GRACE), when the token writes nothing."""
    return tokens.session_for_held_decisions(
        db, session_id=session_id, token=_token(credentials), device="mocap", now=utcnow()
    )


MocapHeldReader = Annotated[TherapySession, Depends(mocap_held_reader)]


def _signed_in(db: DbSession, request: Request, token: str | None) -> Clinician | None:
    try:
        return current_clinician(db, sign_in_token(request, token))
    except DomainError:
        return None


def robot_or_clinician_session(
    session_id: SessionId, request: Request, credentials: DeviceToken, db: DbSession
) -> TherapySession:
    """The session by its robot token, or for a signed-in clinician (the dashboard reads the
    robot's command too); a refusal is the robot token's, as for every device."""
    token = _token(credentials)
    try:
        return service.session_for_device(db, session_id=session_id, token=token, device="robot")
    except DomainError as refused:
        clinician = _signed_in(db, request, token)
        if clinician is None or clinician.is_researcher:
            raise refused from None
    return service.get_session(db, clinician=clinician, session_id=session_id)


RobotOrClinicianSession = Annotated[TherapySession, Depends(robot_or_clinician_session)]


def clinician_session(
    session_id: SessionId, clinician: ClinicianOnly, db: DbSession
) -> TherapySession:
    """A session of the signed-in clinician's patients (any, for an admin), to read."""
    return service.get_session(db, clinician=clinician, session_id=session_id)


ClinicianSession = Annotated[TherapySession, Depends(clinician_session)]


def session_to_manage(
    session_id: SessionId, clinician: SessionClinician, db: DbSession
) -> TherapySession:
    """A session of the signed-in clinician's patients (any, for an admin), locked to change
    its device tokens; another clinician's answers as a missing one (404)."""
    return service.get_session(db, clinician=clinician, session_id=session_id, lock=True)


ManagedSession = Annotated[TherapySession, Depends(session_to_manage)]

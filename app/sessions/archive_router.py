"""Archive endpoints: a clinician files a session away from the list, or brings it back."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import DbSession, UnitOfWorkRoute
from app.db import utcnow
from app.sessions import archive, service, views
from app.sessions.auth import SessionClinician, SessionId
from app.sessions.schemas import SessionRead

router = APIRouter(tags=["sessions"], route_class=UnitOfWorkRoute)


@router.post(
    "/sessions/{session_id}/archive",
    response_model=SessionRead,
    summary="Archive a session: the list hides it unless asked (?archived=true or all)",
    description="For sessions not started or over; one running or paused is refused (409). "
    "Nothing in the session changes, and its log takes no entry.",
)
def archive_session(session_id: SessionId, clinician: SessionClinician, db: DbSession) -> dict:
    now = utcnow()
    session = service.get_session(db, clinician=clinician, session_id=session_id, lock=True)
    archive.archive(session, now=now)
    return views.session_read(db, session, now=now)


@router.post(
    "/sessions/{session_id}/unarchive",
    response_model=SessionRead,
    summary="Bring an archived session back into the list",
)
def unarchive_session(session_id: SessionId, clinician: SessionClinician, db: DbSession) -> dict:
    session = service.get_session(db, clinician=clinician, session_id=session_id, lock=True)
    archive.unarchive(session)
    return views.session_read(db, session, now=utcnow())

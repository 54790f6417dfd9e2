"""The study view's endpoints: who took part and their finished sessions' timelines."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from fastapi import APIRouter
from pydantic import BaseModel, Field

from app.api.deps import DbSession, UnitOfWorkRoute
from app.db import utcnow
from app.reports import study
from app.reports.auth import StudiedSession, StudyPseudonyms, StudyReader

router = APIRouter(tags=["reports"], route_class=UnitOfWorkRoute)


class StudiedSessionRead(BaseModel):
    id: int = Field(description="the session's id: its timeline is /api/studies/sessions/{id}")
    protocol: str = Field(description="the protocol it ran")
    learner: str = Field(description="the learner it used")
    personality: str = Field(description="its parameter set: extrovert or introvert")
    created_at: datetime = Field(description="when it was created (UTC)")


class ParticipantRead(BaseModel):
    pseudonym: str = Field(
        description="the participant's stable pseudonym (R- and 10 letters or digits): a "
        "keyed HMAC of the patient's id, the same in every study export of this server"
    )
    code: str | None = Field(description="the clinic's patient code; null for a researcher")
    patient_id: int | None = Field(description="the patient's id; null for a researcher")
    personality: str | None = Field(description="from the patient's latest intake")
    sessions: list[StudiedSessionRead] = Field(description="finished sessions, newest first")


@router.get(
    "/studies/participants",
    response_model=list[ParticipantRead],
    summary="Everyone with a finished session to study, with those sessions",
    description="A clinician gets their own patients, an admin everyone; a researcher "
    "everyone, under pseudonyms only (no code, no patient id). Pass pseudonyms as "
    "`participants` to GET /api/studies/export.",
)
def list_participants(
    reader: StudyReader, pseudonyms: StudyPseudonyms, db: DbSession
) -> list[dict[str, Any]]:
    return study.participants(db, reader=reader, pseudonyms=pseudonyms)


@router.get(
    "/studies/sessions/{session_id}",
    summary="A finished session's timeline as study data (no free text)",
    description="What GET /api/sessions/{id}/timeline gives, with notes, a clinician's own "
    "reasons and the names of clinicians withheld. A session that is "
    "not finished, or not one the reader may study, is a 404 like a missing one.",
    responses={404: {"description": "no such finished session to study"}},
)
def studied_timeline(session: StudiedSession, db: DbSession) -> dict:
    return study.study_timeline(db, session=session, now=utcnow())

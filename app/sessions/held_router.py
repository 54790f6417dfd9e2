"""Held events: the scale bridge reports what the server would not count; a clinician decides."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from fastapi import APIRouter, BackgroundTasks, Path, Request
from pydantic import AwareDatetime, BaseModel, Field

from app.api.deps import CurrentClinician, DbSession, UnitOfWorkRoute
from app.db import utcnow
from app.sessions import held, service
from app.sessions.router import DeviceToken, SessionId
from app.sessions.schemas import ExerciseEventIn, Strict

router = APIRouter(tags=["sessions"], route_class=UnitOfWorkRoute)
EventId = Annotated[str, Path(description="the held event's id (its idempotency key)")]


class HeldEventIn(ExerciseEventIn):
    reason: str = Field(min_length=1, max_length=300, description="why the server did not count it")
    estimated_at: AwareDatetime | None = Field(
        None,
        description="the bridge's best estimate of when it happened in the server's time "
        "(its own clock corrected by the offset it measured), if it differs from occurred_at",
    )


class HeldBatchIn(BaseModel):
    model_config = Strict

    events: list[HeldEventIn] = Field(min_length=1, max_length=500, description="1-500 events")


class HeldResult(BaseModel):
    id: str = Field(description="the event's id")
    status: Literal["held", "accepted", "discarded"] = Field(
        description="'held': waiting for a clinician; 'accepted': counted; 'discarded'"
    )


class HeldResults(BaseModel):
    results: list[HeldResult] = Field(description="one per event, in the order sent")


class HeldEventRead(BaseModel):
    id: str = Field(description="the event's id (its idempotency key)")
    occurred_at: datetime = Field(description="the time the bridge stamped it with")
    estimated_at: datetime | None = Field(description="the bridge's corrected estimate")
    count: int = Field(description="exercises (pencils) in the event")
    weight_grams: float | None = Field(description="the scale's stable reading")
    reason: str = Field(description="why the server did not count it")
    held_at: datetime = Field(description="when the bridge first reported it")
    status: Literal["held", "accepted", "discarded"] = Field(description="what became of it")
    resolved_by: str | None = Field(None, description="the clinician who decided")
    resolved_at: datetime | None = Field(None, description="when")


def _notify(request: Request, background: BackgroundTasks, session_id: int) -> None:
    background.add_task(request.app.state.hub.notify, session_id)


@router.post(
    "/sessions/{session_id}/held-events",
    response_model=HeldResults,
    summary="The scale bridge reports the events the server would not count (scale token)",
    description="Each new one is logged as held for a clinician to accept or discard; the "
    "answer says for each whether it is still held, was accepted (counted) or discarded, "
    "so the bridge can let it go.",
)
def report_held(
    session_id: SessionId,
    body: HeldBatchIn,
    credentials: DeviceToken,
    db: DbSession,
    request: Request,
    background: BackgroundTasks,
) -> dict:
    token = credentials.credentials if credentials else None
    session = service.session_for_device(
        db, session_id=session_id, token=token, device="scale", lock=True
    )
    events = [e.model_dump(mode="json") for e in body.events]
    results = held.report_held(db, session=session, events=events, now=utcnow())
    _notify(request, background, session_id)
    return {"results": results}


@router.get(
    "/sessions/{session_id}/held-events",
    response_model=list[HeldEventRead],
    summary="Events the scale bridge holds because the server did not count them",
)
def list_held(session_id: SessionId, clinician: CurrentClinician, db: DbSession) -> list:
    session = service.get_session(db, clinician=clinician, session_id=session_id)
    return held.held_events(db, session=session)


def _resolve(resolution: str):
    def endpoint(
        session_id: SessionId,
        event_id: EventId,
        clinician: CurrentClinician,
        db: DbSession,
        request: Request,
        background: BackgroundTasks,
    ) -> dict:
        session = service.get_session(db, clinician=clinician, session_id=session_id, lock=True)
        event = held.resolve_held(
            db,
            session=session,
            event_id=event_id,
            resolution=resolution,
            clinician=clinician,
            now=utcnow(),
        )
        _notify(request, background, session_id)
        return event

    return endpoint


router.post(
    "/sessions/{session_id}/held-events/{event_id}/accept",
    response_model=HeldEventRead,
    summary="Count a held event now, in the running window (its time stays in the log)",
)(_resolve("accepted"))
router.post(
    "/sessions/{session_id}/held-events/{event_id}/discard",
    response_model=HeldEventRead,
    summary="Discard a held event: it is never counted",
)(_resolve("discarded"))

"""Held events: a bridge reports what the server would not use; a clinician decides.

The scale's pencils (``/held-events``) and motion capture's frames (``/held-frames``) are one
list for the clinician; the motion-capture bridge's health comes in here too (``/mocap-health``).
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Path, Response
from pydantic import BaseModel, Field

from app.api.deps import DbSession, UnitOfWorkRoute
from app.db import utcnow
from app.sessions import device_health, held
from app.sessions.auth import (
    ClinicianSession,
    MocapHeldReader,
    MocapSession,
    ScaleSession,
    SessionId,
)
from app.sessions.router import Control, ControlDep, WakeStreams
from app.sessions.schemas import HeldBatchIn, HeldFramesIn, MocapHealthIn

router = APIRouter(tags=["sessions"], route_class=UnitOfWorkRoute)
EventId = Annotated[str, Path(description="the held event's id (its idempotency key)")]


class HeldResult(BaseModel):
    id: str = Field(description="the event's id")
    status: Literal["held", "accepted", "discarded"] = Field(
        description="'held': waiting for a clinician; 'accepted': counted; 'discarded'"
    )


class HeldResults(BaseModel):
    results: list[HeldResult] = Field(description="one per event, in the order sent")


class HeldEventRead(BaseModel):
    id: str = Field(description="the event's id (its idempotency key)")
    kind: Literal["exercise", "pose"] = Field(
        description="'exercise': the scale's pencils; 'pose': motion-capture frames (which can "
        "only be discarded: their behaviour was scored without them)"
    )
    occurred_at: datetime = Field(description="the time the bridge stamped it (the first frame)")
    estimated_at: datetime | None = Field(None, description="the bridge's corrected estimate")
    count: int | None = Field(None, description="exercises (pencils) in the event")
    weight_grams: float | None = Field(None, description="the scale's stable reading")
    frames: int | None = Field(None, description="motion-capture frames in the batch")
    last_at: datetime | None = Field(None, description="the batch's last frame's time")
    reason: str = Field(description="why the server did not count it")
    held_at: datetime = Field(description="when the bridge first reported it")
    status: Literal["held", "accepted", "discarded"] = Field(description="what became of it")
    resolved_by: str | None = Field(None, description="the clinician who decided")
    resolved_at: datetime | None = Field(None, description="when")
    counted_after_end: bool = Field(
        False, description="accepted once the session had ended: in its total, not in learning"
    )


@router.post(
    "/sessions/{session_id}/held-events",
    response_model=HeldResults,
    summary="The scale bridge reports the events the server would not count (scale token)",
    description="Each new one is logged as held for a clinician to accept or discard; the "
    "answer says for each whether it is still held, was accepted (counted) or discarded, "
    "so the bridge can let it go.",
)
def report_held(body: HeldBatchIn, session: ScaleSession, db: DbSession, wake: WakeStreams) -> dict:
    events = [e.model_dump(mode="json") for e in body.events]
    results = held.report_held(db, session=session, events=events, now=utcnow())
    wake(session.id)
    return {"results": results}


@router.post(
    "/sessions/{session_id}/held-frames",
    response_model=HeldResults,
    summary="The motion-capture bridge reports frames the server refused for their time "
    "(mocap token)",
    description="Each new batch is logged as held (pose_held) for a clinician to discard; the "
    "answer says for each whether it is still held or was discarded, so the bridge can let "
    "it go.",
)
def report_held_frames(
    body: HeldFramesIn, session: MocapSession, db: DbSession, wake: WakeStreams
) -> dict:
    batches = [b.model_dump(mode="json") for b in body.batches]
    results = held.report_held(db, session=session, events=batches, now=utcnow(), type="pose_held")
    wake(session.id)
    return {"results": results}


@router.get(
    "/sessions/{session_id}/held-frames",
    response_model=HeldResults,
    summary="What became of the frames the motion-capture bridge holds (mocap token, also for "
    "24 h after the end)",
    description="Read only: for each batch of frames held in this session, whether it is still "
    "held or a clinician discarded it. The mocap token expires with the session, but reads "
    "this for 24 hours after its end, so that a bridge refused at the end (or run again on its "
    "spool) lets go of the frames a clinician discarded since.",
)
def held_frame_decisions(session: MocapHeldReader, db: DbSession) -> dict:
    frames = [e for e in held.held_events(db, session=session) if e["kind"] == "pose"]
    return {"results": [{"id": e["id"], "status": e["status"]} for e in frames]}


@router.post(
    "/sessions/{session_id}/mocap-health",
    status_code=204,
    summary="The motion-capture bridge reports its health (mocap token)",
    description="As the scale's health: every few seconds, and at once when the state changes; "
    "motion capture shows 'missing' after 15 s without it or a pose batch. The log keeps a "
    "`mocap_health` entry when status, problems, spool or held change, and every 30 s "
    "otherwise.",
)
def post_mocap_health(
    body: MocapHealthIn, session: MocapSession, db: DbSession, wake: WakeStreams
) -> Response:
    if device_health.report(db, session=session, device="mocap", body=body, now=utcnow()):
        wake(session.id)
    return Response(status_code=204)


@router.get(
    "/sessions/{session_id}/held-events",
    response_model=list[HeldEventRead],
    summary="Events (pencils, motion-capture frames) a bridge holds because the server did "
    "not use them",
)
def list_held(session: ClinicianSession, db: DbSession) -> list:
    return held.held_events(db, session=session)


def _resolve(control: Control, session_id: int, event_id: str, resolution: str) -> dict[str, Any]:
    session = control.session(session_id)
    event = held.resolve_held(
        control.db,
        session=session,
        event_id=event_id,
        resolution=resolution,
        clinician=control.clinician,
        now=utcnow(),
    )
    control.wake(session_id)
    return event


@router.post(
    "/sessions/{session_id}/held-events/{event_id}/accept",
    response_model=HeldEventRead,
    summary="Count a held event now, in the running window (its time stays in the log)",
    description="In a session that has ended, it is counted as a late correction: it adds to "
    "the session's total (logged as exercise_counted_late) but to no window, and the learner "
    "never learns from it.",
)
def accept_held(session_id: SessionId, event_id: EventId, control: ControlDep) -> dict:
    return _resolve(control, session_id, event_id, "accepted")


@router.post(
    "/sessions/{session_id}/held-events/{event_id}/discard",
    response_model=HeldEventRead,
    summary="Discard a held event: it is never counted (also once the session has ended); "
    "the only decision for motion-capture frames",
)
def discard_held(session_id: SessionId, event_id: EventId, control: ControlDep) -> dict:
    return _resolve(control, session_id, event_id, "discarded")

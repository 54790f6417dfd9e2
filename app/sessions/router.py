"""Session endpoints: the clinician's controls, the scale's events, the robot's command."""

from __future__ import annotations

import time
from dataclasses import dataclass
from datetime import date
from typing import Annotated, Any

from fastapi import APIRouter, BackgroundTasks, Depends, Query, Request, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session
from sse_starlette.sse import EventSourceResponse
from starlette.concurrency import run_in_threadpool

from app.accounts.models import Clinician
from app.accounts.service import still_signed_in
from app.adaptation.learners import LEARNERS
from app.adaptation.protocols import PROTOCOLS
from app.api.deps import (
    CurrentClinician,
    DbSession,
    SettingsDep,
    SignInToken,
    UnitOfWorkRoute,
    current_clinician,
    sign_in_token,
)
from app.api.ids import MAX_ID, id_in_path
from app.db import utcnow
from app.errors import DomainError
from app.sessions import listing, prior, scale_health, service, views
from app.sessions.hub import Sent, sent
from app.sessions.schemas import (
    At,
    ClockIn,
    EventRead,
    ExerciseBatchIn,
    ExerciseResults,
    NoteIn,
    OverrideIn,
    RobotCommand,
    ScaleHealthIn,
    SessionCreate,
    SessionCreated,
    SessionPage,
    SessionRead,
    StopIn,
    SurveyIn,
    VerifyRead,
)
from app.sessions.survey_intervals import survey_intervals

router = APIRouter(tags=["sessions"], route_class=UnitOfWorkRoute)
device_bearer = HTTPBearer(auto_error=False, description="the session's scale or robot token")
DeviceToken = Annotated[HTTPAuthorizationCredentials | None, Depends(device_bearer)]
SessionId = id_in_path("session")


def _notify(request: Request, background: BackgroundTasks, session_id: int) -> None:
    # Background tasks run after the response, so after the commit: streams read it.
    background.add_task(request.app.state.hub.notify, session_id)


@router.get("/protocols", summary="The protocols a session can run")
def list_protocols(_: CurrentClinician) -> list[dict[str, Any]]:
    # Each parameter as a client shows it: kind, unit, bounds, labels, axis, bins, entry.
    return [
        {**p.to_json(), "spaces": {k: s.display() for k, s in p.spaces.items()}}
        for p in PROTOCOLS.values()
    ]


@router.get("/learners", summary="The learners a session can use")
def list_learners(_: CurrentClinician) -> list[dict[str, Any]]:
    return [
        {"name": name, "summary": cls.summary_line, "options": dict(cls.option_defaults)}
        for name, cls in LEARNERS.items()
        if name != "oracle"
    ]


@router.post(
    "/sessions",
    status_code=201,
    response_model=SessionCreated,
    summary="Create a session for a patient",
    description="The patient's latest intake picks the protocol's parameter set. The "
    "answer holds the scale's and the robot's device tokens: they are shown only here.",
)
def create_session(body: SessionCreate, clinician: CurrentClinician, db: DbSession) -> dict:
    now = utcnow()
    created = service.create_session(db, clinician=clinician, data=body, now=now)
    return {
        **views.session_read(db, created.session, now=now),
        "scale_token": created.scale_token,
        "robot_token": created.robot_token,
        "mocap_token": created.mocap_token,
    }


@router.get(
    "/sessions",
    response_model=SessionPage,
    summary="Sessions, newest first, a page at a time",
    description="A summary of each session from its row (its time does not grow with "
    "history). Filters combine; `total` counts every match; pass `next_cursor` as `cursor` "
    "for the next page.",
)
def list_sessions(
    clinician: CurrentClinician,
    db: DbSession,
    patient_id: Annotated[
        int | None, Query(ge=1, le=MAX_ID, description="only this patient's sessions")
    ] = None,
    status: Annotated[
        list[str] | None, Query(description="only sessions in these statuses (repeatable)")
    ] = None,
    created_from: Annotated[
        date | None, Query(description="created on or after this day (ISO date, UTC)")
    ] = None,
    created_to: Annotated[
        date | None, Query(description="created on or before this day (ISO date, UTC)")
    ] = None,
    q: Annotated[
        str | None, Query(max_length=64, description="patient codes containing this text")
    ] = None,
    archived: Annotated[
        str, Query(description="'false': hide archived sessions; 'true': only them; 'all'")
    ] = "false",
    limit: Annotated[int, Query(ge=1, le=500, description="at most this many items")] = 50,
    cursor: Annotated[
        str | None, Query(max_length=200, description="next_cursor of the previous page")
    ] = None,
) -> dict:
    filters = listing.Filters(
        patient_id=patient_id,
        statuses=tuple(status or ()),
        created_from=created_from,
        created_to=created_to,
        q=q,
        archived=archived,
    )
    return listing.session_page(
        db, clinician=clinician, filters=filters, limit=limit, cursor=cursor
    )


@router.get("/priors", summary="What a new session of a patient could start from")
def list_priors(
    clinician: CurrentClinician,
    db: DbSession,
    patient_id: Annotated[
        int, Query(ge=1, le=MAX_ID, description="the patient of the new session")
    ],
    protocol: Annotated[str, Query(description="the protocol it would run")],
    learner: Annotated[str, Query(description="the learner it would use")] = "thompson",
) -> dict[str, Any]:
    return prior.priors(
        db, clinician=clinician, patient_id=patient_id, protocol=protocol, learner=learner
    )


@router.get("/sessions/{session_id}", response_model=SessionRead, summary="One session")
def get_session(session_id: SessionId, clinician: CurrentClinician, db: DbSession) -> dict:
    session = service.get_session(db, clinician=clinician, session_id=session_id)
    return views.session_read(db, session, now=utcnow())


@dataclass(frozen=True)
class Control:
    """What a clinician's action on a session needs: who, the transaction, the notifier."""

    clinician: Clinician
    db: Session
    request: Request
    background: BackgroundTasks

    def act(self, session_id: int, action: str, **data: Any) -> dict:
        now = utcnow()
        session = service.get_session(
            self.db, clinician=self.clinician, session_id=session_id, lock=True
        )
        service.act(self.db, session=session, action=action, now=now, **data)
        # Background tasks run after the response, so after the commit: streams read it.
        self.background.add_task(self.request.app.state.hub.notify, session_id)
        return views.session_read(self.db, session, now=now)


def _control(
    clinician: CurrentClinician, db: DbSession, request: Request, background: BackgroundTasks
) -> Control:
    return Control(clinician, db, request, background)


ControlDep = Annotated[Control, Depends(_control)]

ACTIONS = {
    "start": "Start the session (simulated sessions give 'at')",
    "pause": "Pause: session time stops, exercises are not counted",
    "resume": "Resume a paused session",
    "freeze": "Freeze learning: the robot holds its behaviour until unfrozen",
    "unfreeze": "Let the learner adapt again",
}
ENDINGS = {
    "stop": "Stop the session; it is finished (simulated sessions give 'at')",
    "abort": "Abort the session: it ends without counting as finished",
}


def _register(action: str, summary: str, body_type: type[At]) -> None:
    def endpoint(session_id: SessionId, control: ControlDep, body=None) -> dict:
        data = (body or body_type()).model_dump()
        return control.act(session_id, action, **data)

    # The body's type is this action's (set here: string annotations cannot name it).
    endpoint.__annotations__["body"] = body_type | None
    endpoint.__name__ = f"{action}_session"
    router.post(f"/sessions/{{session_id}}/{action}", response_model=SessionRead, summary=summary)(
        endpoint
    )


for _action, _summary in ACTIONS.items():
    _register(_action, _summary, At)
for _action, _summary in ENDINGS.items():
    _register(_action, _summary, StopIn)


@router.post(
    "/sessions/{session_id}/override",
    response_model=SessionRead,
    summary="Set parameters by hand (logged as a clinician override); learning waits",
)
def override(session_id: SessionId, body: OverrideIn, control: ControlDep) -> dict:
    return control.act(session_id, "override", parameters=body.parameters)


@router.delete(
    "/sessions/{session_id}/override",
    response_model=SessionRead,
    summary="End the clinician override: the learner decides again",
)
def clear_override(session_id: SessionId, control: ControlDep) -> dict:
    return control.act(session_id, "clear_override")


@router.post(
    "/sessions/{session_id}/notes",
    response_model=SessionRead,
    status_code=201,
    summary="Add a note to the session's timeline",
)
def add_note(session_id: SessionId, body: NoteIn, control: ControlDep) -> dict:
    return control.act(session_id, "note", text=body.text)


@router.post(
    "/sessions/{session_id}/survey",
    response_model=SessionRead,
    status_code=201,
    summary="Record the patient's post-session survey (Tapus 2008 Sec. IV-B)",
)
def add_survey(session_id: SessionId, body: SurveyIn, control: ControlDep) -> dict:
    session = service.get_session(control.db, clinician=control.clinician, session_id=session_id)
    space = service.machine_of(session).engine.space
    preferred = space.as_dict(space.check(body.preferred))
    survey: dict[str, Any] = {"preferred": preferred, "ratings": body.ratings}
    if body.acceptable:
        survey["acceptable"] = survey_intervals(space, body.acceptable)
    return control.act(session_id, "survey", survey=survey)


@router.post(
    "/sessions/{session_id}/clock",
    response_model=SessionRead,
    summary="Move a simulated session's clock; windows that ended close",
)
def move_clock(session_id: SessionId, body: ClockIn, control: ControlDep) -> dict:
    return control.act(session_id, "clock", at=body.now)


@router.post(
    "/sessions/{session_id}/exercise-events",
    response_model=ExerciseResults,
    summary="The scale's exercise events (scale token)",
    description="Each event is counted once: an event sent again with the same id and body "
    "is a 'duplicate'; the same id with another body is refused (409) and nothing in the "
    "request is stored.",
)
def post_exercise_events(
    session_id: SessionId,
    body: ExerciseBatchIn,
    credentials: DeviceToken,
    db: DbSession,
    settings: SettingsDep,
    request: Request,
    background: BackgroundTasks,
) -> dict:
    token = credentials.credentials if credentials else None
    session = service.session_for_device(
        db, session_id=session_id, token=token, device="scale", lock=True
    )
    now = utcnow()
    results = service.post_exercises(
        db, session=session, events=body.events, now=now, settings=settings
    )
    session.scale_seen_at = now  # the scale is heard: its readiness (scale_health.py)
    _notify(request, background, session_id)
    return {"results": results, "exercise_total": session.exercise_total}


@router.post(
    "/sessions/{session_id}/scale-health",
    status_code=204,
    summary="The scale bridge reports its health (scale token)",
    description="Send it every few seconds, and at once when the state changes: the "
    "dashboard shows the scale 'missing' after 15 s without it or an exercise post. The log "
    "keeps a `scale_health` entry when status, problems, spool or held change, and every "
    "30 s otherwise.",
)
def post_scale_health(
    session_id: SessionId,
    body: ScaleHealthIn,
    credentials: DeviceToken,
    db: DbSession,
    request: Request,
    background: BackgroundTasks,
) -> Response:
    token = credentials.credentials if credentials else None
    session = service.session_for_device(
        db, session_id=session_id, token=token, device="scale", lock=True
    )
    if scale_health.report(db, session=session, body=body, now=utcnow()):
        _notify(request, background, session_id)
    return Response(status_code=204)


@router.get(
    "/sessions/{session_id}/robot-command",
    response_model=RobotCommand,
    summary="What the robot should do now (robot token, or a clinician)",
    description="Poll it, or follow the stream; `version` changes whenever the behaviour "
    "changes. Levels are numbered as the paper's Ids, from 1.",
)
def get_robot_command(
    session_id: SessionId, request: Request, credentials: DeviceToken, db: DbSession
) -> dict:
    token = credentials.credentials if credentials else None
    try:
        session = service.session_for_device(db, session_id=session_id, token=token, device="robot")
    except DomainError as device_error:
        try:
            clinician = current_clinician(db, sign_in_token(request, token))
        except DomainError:
            raise device_error from None
        session = service.get_session(db, clinician=clinician, session_id=session_id)
    return views.robot_command(session)


@router.get(
    "/sessions/{session_id}/events",
    response_model=list[EventRead],
    summary="The session's log after a sequence number",
)
def get_events(
    session_id: SessionId,
    clinician: CurrentClinician,
    db: DbSession,
    after: Annotated[int, Query(ge=0, description="return entries with seq > after")] = 0,
    limit: Annotated[int, Query(ge=1, le=5000, description="at most this many entries")] = 1000,
) -> list:
    service.get_session(db, clinician=clinician, session_id=session_id)
    return service.events_of(db, session_id=session_id, after=after, limit=limit)


@router.get(
    "/sessions/{session_id}/stream",
    summary="The session's log as Server-Sent Events",
    description="Each event's id is its sequence number; reconnect with Last-Event-ID (or "
    "?after=) to resume where the stream stopped.",
    response_class=Response,
)
async def stream(
    session_id: SessionId,
    request: Request,
    clinician: CurrentClinician,
    token: SignInToken,
    db: DbSession,
    after: Annotated[
        int, Query(ge=0, description="start after this seq (Last-Event-ID wins if sent)")
    ] = 0,
) -> EventSourceResponse:
    await run_in_threadpool(service.get_session, db, clinician=clinician, session_id=session_id)
    header = request.headers.get("last-event-id", "")
    last = int(header) if header.isdigit() else after
    state = request.app.state
    hub = state.hub

    def read_now(session_id: int, since: int) -> list[dict]:
        with state.sessionmaker(bind=state.reader) as reader:
            return [
                EventRead.model_validate(e, from_attributes=True).model_dump(mode="json")
                for e in service.events_of(reader, session_id=session_id, after=since, limit=500)
            ]

    async def read(session_id: int, since: int) -> list[dict]:
        async with state.database_slots.slot(wait=True):
            return await run_in_threadpool(read_now, session_id, since)

    def latest_now(ids: list[int]) -> dict[int, int]:
        with state.sessionmaker(bind=state.reader) as reader:
            return service.last_seqs(reader, session_ids=ids)

    async def latest(ids: list[int]) -> dict[int, int]:
        async with state.database_slots.slot(wait=True):
            return await run_in_threadpool(latest_now, ids)

    def message(entry: Sent) -> dict:
        # retry: after a server restart the browser comes back within a second.
        return {"id": str(entry.seq), "event": entry.type, "data": entry.data, "retry": 1000}

    checked = 0.0

    async def signed_in(*, delivering: bool) -> bool:
        # The stream ends once its sign-in does (sign-out, expiry): checked before anything is
        # delivered, and at most once a second while there is nothing to deliver.
        nonlocal checked
        if not delivering and time.monotonic() - checked < 1.0:
            return True
        checked = time.monotonic()
        async with state.database_slots.slot(wait=True):
            return await run_in_threadpool(still_signed_in, request.app, token)

    async def events():
        nonlocal last
        # Its own way back to the present (a new page, Last-Event-ID), then the shared feed.
        while True:
            batch = [sent(e) for e in await read(session_id, last)]
            if not await signed_in(delivering=bool(batch)):
                return
            for entry in batch:
                last = entry.seq
                yield message(entry)
            if len(batch) < 500:
                break
        feed = hub.join(session_id, last, read, latest)
        try:
            await feed.refresh()  # what was committed between the read and joining
            while not await request.is_disconnected():
                new = feed.after(last)
                if new is None:  # fell behind the feed's buffer: read back on its own
                    new = [sent(e) for e in await read(session_id, last)]
                if not await signed_in(delivering=bool(new)):
                    return
                for entry in new:
                    last = entry.seq
                    yield message(entry)
                if not new:
                    await feed.wait(last)
        finally:
            hub.leave(feed)

    return EventSourceResponse(events(), ping=15)


@router.get("/sessions/{session_id}/timeline", summary="What the dashboard draws")
def get_timeline(session_id: SessionId, clinician: CurrentClinician, db: DbSession) -> dict:
    session = service.get_session(db, clinician=clinician, session_id=session_id)
    return views.session_timeline(db, session, now=utcnow())


@router.get(
    "/sessions/{session_id}/verify",
    response_model=VerifyRead,
    summary="Replay the log and check it gives the stored state exactly",
)
def verify(session_id: SessionId, clinician: CurrentClinician, db: DbSession) -> dict:
    session = service.get_session(db, clinician=clinician, session_id=session_id)
    return service.verify(db, session=session)

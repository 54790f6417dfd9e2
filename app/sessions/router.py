"""Session endpoints: the clinician's controls, the scale's events, the robot's command."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from datetime import date, datetime
from typing import Annotated, Any

from fastapi import APIRouter, BackgroundTasks, Depends, Query, Request, Response
from pydantic import BaseModel, ValidationError
from sqlalchemy.orm import Session
from sse_starlette.sse import EventSourceResponse
from starlette.concurrency import run_in_threadpool

from app.accounts.models import Clinician
from app.accounts.service import signed_in_hashes, token_hash
from app.adaptation.learners import LEARNERS, learners_for
from app.adaptation.protocol import PERSONALITIES
from app.adaptation.protocols import PROTOCOLS
from app.api.deps import DbSession, SignInToken, UnitOfWorkRoute
from app.api.ids import MAX_ID
from app.api.unit_of_work import LeanPath, LeanWork, lean_path
from app.audit.service import record
from app.audit.web import client_of
from app.db import utcnow
from app.sessions import device_health, listing, prior, service, views
from app.sessions.auth import (
    ClinicianSession,
    ReferenceReader,
    RobotOrClinicianSession,
    ScaleSession,
    SessionClinician,
    SessionId,
    plain_device_request,
)
from app.sessions.entry_types import TYPES
from app.sessions.hub import SignIns, sent
from app.sessions.models import TherapySession
from app.sessions.notify import handed
from app.sessions.schemas import (
    At,
    ClockIn,
    EventRead,
    EventTypes,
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

router = APIRouter(tags=["sessions"], route_class=UnitOfWorkRoute)


async def wake_streams(
    request: Request, background: BackgroundTasks, db: DbSession
) -> Callable[[int], None]:
    """Wakes a session's streams once the response is sent."""
    hub = request.app.state.hub

    def wake(session_id: int) -> None:
        # Background tasks run after the response, so after the commit: streams read it,
        # unless the commit handed them its entries already (notify.py).
        async def notify() -> None:
            hub.notify(session_id, handed(db, session_id))

        background.add_task(notify)

    return wake


WakeStreams = Annotated[Callable[[int], None], Depends(wake_streams)]


def plain_device_post(
    device: str,
    model: type[BaseModel],
    handle: Callable[[Any, TherapySession, Session, Request], Response],
) -> LeanPath:
    """A lean path for a device's post (unit_of_work.lean_path): a plainly well-formed one,
    its body read as ``model``, is handled on the session its ``device`` token locks."""

    def prepare(request: Request, body: bytes) -> LeanWork | None:
        ids = plain_device_request(request)
        if ids is None or request.headers.get("content-type") != "application/json":
            return None
        try:
            parsed = model.model_validate_json(body)
        except ValidationError:
            return None  # FastAPI's way answers it, with its 422 body
        session_id, token = ids

        def work(db: Session) -> Response:
            session = service.session_for_device(
                db, session_id=session_id, token=token, device=device, lock=True
            )
            return handle(parsed, session, db, request)

        return work

    return prepare


# The devices' routes come first: the router tries its routes in order, and these are
# posted to many times a second (each route tried before costs a match, twice over).
@router.post(
    "/sessions/{session_id}/exercise-events",
    response_model=ExerciseResults,
    summary="The scale's exercise events (scale token)",
    description="Each event is counted once: an event sent again with the same id and body "
    "is a 'duplicate'; the same id with another body is refused (409) and nothing in the "
    "request is stored.",
)
# (By name, in a lambda: the endpoint is defined under its mark.)
@lean_path(plain_device_post("scale", ExerciseBatchIn, lambda *args: post_exercise_events(*args)))
def post_exercise_events(
    body: ExerciseBatchIn, session: ScaleSession, db: DbSession, request: Request
) -> Response:
    # No WakeStreams: every entry this appends is handed to this worker's streams by the
    # commit itself (notify.py), and other workers learn of it by NOTIFY or their poll; a
    # wake-up after the response would find nothing new, at a dependency and a task a post.
    now = utcnow()
    # The settings from the app, not a dependency: each one FastAPI solves costs a post.
    settings = request.app.state.settings
    results = service.post_exercises(
        db, session=session, events=body.events, now=now, settings=settings
    )
    # Serialised here, in the endpoint's thread: an answer FastAPI validates against
    # response_model costs another hop to a worker thread (and what the docs show is kept).
    answer = ExerciseResults(results=results, exercise_total=session.exercise_total)
    return Response(answer.model_dump_json(), media_type="application/json")


@router.post(
    "/sessions/{session_id}/scale-health",
    status_code=204,
    summary="The scale bridge reports its health (scale token)",
    description="Send it every few seconds, and at once when the state changes: the "
    "dashboard shows the scale 'missing' after 15 s without it or an exercise post. The log "
    "keeps a `scale_health` entry when status, problems, spool or held change, and every "
    "30 s otherwise.",
)
@lean_path(plain_device_post("scale", ScaleHealthIn, lambda *args: post_scale_health(*args)))
def post_scale_health(
    body: ScaleHealthIn, session: ScaleSession, db: DbSession, request: Request
) -> Response:
    # No WakeStreams: an entry it logs reaches the streams with the commit (as an exercise's).
    device_health.report(db, session=session, device="scale", body=body, now=utcnow())
    return Response(status_code=204)


@router.get(
    "/event-types",
    response_model=EventTypes,
    summary="Every kind of entry a session's log holds",
    description="Who sends each, whether it ends the session, whether the timeline marks it; "
    "a stream names its events by these types.",
)
def list_event_types(_: ReferenceReader) -> dict:
    return {"items": [t.to_json() for t in TYPES]}


@router.get("/protocols", summary="The protocols a session can run")
def list_protocols(_: ReferenceReader) -> list[dict[str, Any]]:
    # Each parameter as a client shows it: kind, unit, bounds, labels, axis, bins, entry.
    return [
        {
            **p.to_json(),
            "spaces": {k: s.display() for k, s in p.spaces.items()},
            # The learners that can search its parameters: the new-session page offers these.
            "learners": [n for n in learners_for(p.space(PERSONALITIES[0])) if n != "oracle"],
        }
        for p in PROTOCOLS.values()
    ]


@router.get("/learners", summary="The learners a session can use")
def list_learners(_: ReferenceReader) -> list[dict[str, Any]]:
    return [
        {
            "name": name,
            "summary": cls.summary_line,
            "options": dict(cls.option_defaults),
            "supports": list(cls.supports),
        }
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
def create_session(
    body: SessionCreate, clinician: SessionClinician, request: Request, db: DbSession
) -> dict:
    now = utcnow()
    created = service.create_session(db, clinician=clinician, data=body, now=now)
    record(
        db,
        actor=clinician.username,
        action="session.create",
        target=f"session:{created.session.id}",
        client=client_of(request),
        detail=body.model_dump(mode="json"),
    )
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
    clinician: SessionClinician,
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
    clinician: SessionClinician,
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
def get_session(session: ClinicianSession, db: DbSession) -> dict:
    return views.session_read(db, session, now=utcnow())


@dataclass(frozen=True)
class Control:
    """What a clinician's control of a session needs: who, the transaction, the streams."""

    clinician: Clinician
    db: Session
    wake: Callable[[int], None]

    def session(self, session_id: int) -> TherapySession:
        return service.get_session(
            self.db, clinician=self.clinician, session_id=session_id, lock=True
        )

    def done(self, session: TherapySession, now: datetime) -> dict:
        self.wake(session.id)
        return views.session_read(self.db, session, now=now)

    def act(self, session_id: int, action: str, **given: Any) -> dict:
        now = utcnow()
        session = self.session(session_id)
        service.act(self.db, session=session, action=action, now=now, **given)
        return self.done(session, now)

    def audit(self, request: Request, action: str, session_id: int, **detail: Any) -> None:
        """Put what the clinician did in the audit log, in the request's transaction."""
        record(
            self.db,
            actor=self.clinician.username,
            action=action,
            target=f"session:{session_id}",
            client=client_of(request),
            detail=detail,
        )


def _control(clinician: SessionClinician, db: DbSession, wake: WakeStreams) -> Control:
    return Control(clinician, db, wake)


ControlDep = Annotated[Control, Depends(_control)]


@router.post(
    "/sessions/{session_id}/start",
    response_model=SessionRead,
    summary="Start the session (simulated sessions give 'at')",
)
def start_session(session_id: SessionId, control: ControlDep, body: At | None = None) -> dict:
    return control.act(session_id, "start", at=(body or At()).at)


@router.post(
    "/sessions/{session_id}/pause",
    response_model=SessionRead,
    summary="Pause: session time stops, exercises are not counted",
)
def pause_session(session_id: SessionId, control: ControlDep, body: At | None = None) -> dict:
    return control.act(session_id, "pause", at=(body or At()).at)


@router.post(
    "/sessions/{session_id}/resume", response_model=SessionRead, summary="Resume a paused session"
)
def resume_session(session_id: SessionId, control: ControlDep, body: At | None = None) -> dict:
    return control.act(session_id, "resume", at=(body or At()).at)


@router.post(
    "/sessions/{session_id}/freeze",
    response_model=SessionRead,
    summary="Freeze learning: the robot holds its behaviour until unfrozen",
)
def freeze_session(session_id: SessionId, control: ControlDep, body: At | None = None) -> dict:
    return control.act(session_id, "freeze", at=(body or At()).at)


@router.post(
    "/sessions/{session_id}/unfreeze",
    response_model=SessionRead,
    summary="Let the learner adapt again",
)
def unfreeze_session(session_id: SessionId, control: ControlDep, body: At | None = None) -> dict:
    return control.act(session_id, "unfreeze", at=(body or At()).at)


@router.post(
    "/sessions/{session_id}/stop",
    response_model=SessionRead,
    summary="Stop the session; it is finished",
    description="An optional reason is logged and shown in the report. Without 'at', a "
    "simulated session stops at its clock.",
)
def stop_session(session_id: SessionId, control: ControlDep, body: StopIn | None = None) -> dict:
    body = body or StopIn()
    return control.act(session_id, "stop", at=body.at, data={"reason": body.reason})


@router.post(
    "/sessions/{session_id}/abort",
    response_model=SessionRead,
    summary="Abort the session: it ends without counting as finished",
    description="An optional reason is logged and shown in the report.",
)
def abort_session(session_id: SessionId, control: ControlDep, body: StopIn | None = None) -> dict:
    body = body or StopIn()
    return control.act(session_id, "abort", at=body.at, data={"reason": body.reason})


@router.post(
    "/sessions/{session_id}/override",
    response_model=SessionRead,
    summary="Set parameters by hand (logged as a clinician override); learning waits",
)
def override(
    session_id: SessionId, body: OverrideIn, control: ControlDep, request: Request
) -> dict:
    answer = control.act(session_id, "override", data={"parameters": body.parameters})
    control.audit(request, "session.override", session_id, parameters=body.parameters)
    return answer


@router.delete(
    "/sessions/{session_id}/override",
    response_model=SessionRead,
    summary="End the clinician override: the learner decides again",
)
def clear_override(session_id: SessionId, control: ControlDep, request: Request) -> dict:
    answer = control.act(session_id, "clear_override")
    control.audit(request, "session.override_cleared", session_id)
    return answer


@router.post(
    "/sessions/{session_id}/notes",
    response_model=SessionRead,
    status_code=201,
    summary="Add a note to the session's timeline",
)
def add_note(session_id: SessionId, body: NoteIn, control: ControlDep) -> dict:
    return control.act(session_id, "note", data={"text": body.text})


@router.post(
    "/sessions/{session_id}/survey",
    response_model=SessionRead,
    status_code=201,
    summary="Record the patient's post-session survey (Tapus 2008 Sec. IV-B)",
)
def add_survey(session_id: SessionId, body: SurveyIn, control: ControlDep) -> dict:
    now = utcnow()
    session = control.session(session_id)
    service.record_survey(control.db, session=session, survey=body, now=now)
    return control.done(session, now)


@router.post(
    "/sessions/{session_id}/clock",
    response_model=SessionRead,
    summary="Move a simulated session's clock; windows that ended close",
)
def move_clock(session_id: SessionId, body: ClockIn, control: ControlDep) -> dict:
    return control.act(session_id, "clock", at=body.now)


@router.get(
    "/sessions/{session_id}/robot-command",
    response_model=RobotCommand,
    summary="What the robot should do now (robot token, or a clinician)",
    description="Poll it, or follow the stream; `version` changes whenever the behaviour "
    "changes. Levels are numbered as the paper's Ids, from 1.",
)
def get_robot_command(session: RobotOrClinicianSession) -> dict:
    return views.robot_command(session)


@router.get(
    "/sessions/{session_id}/events",
    response_model=list[EventRead],
    summary="The session's log after a sequence number",
)
def get_events(
    session: ClinicianSession,
    db: DbSession,
    after: Annotated[int, Query(ge=0, description="return entries with seq > after")] = 0,
    limit: Annotated[int, Query(ge=1, le=5000, description="at most this many entries")] = 1000,
) -> list:
    return service.events_of(db, session_id=session.id, after=after, limit=limit)


async def _signed_in_hashes(state: Any, hashes: list[str]) -> set[str]:
    def now(hashes: list[str]) -> set[str]:
        with state.sessionmaker(bind=state.reader) as db:
            return signed_in_hashes(db, hashes=hashes, now=utcnow())

    async with state.stream_slots.slot(wait=True):
        return await run_in_threadpool(now, hashes)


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
    clinician: SessionClinician,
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
        async with state.stream_slots.slot(wait=True):
            return await run_in_threadpool(read_now, session_id, since)

    def latest_now(ids: list[int]) -> dict[int, int]:
        with state.sessionmaker(bind=state.reader) as reader:
            return service.last_seqs(reader, session_ids=ids)

    async def latest(ids: list[int]) -> dict[int, int]:
        async with state.stream_slots.slot(wait=True):
            return await run_in_threadpool(latest_now, ids)

    if hub.sign_ins is None:
        hub.sign_ins = SignIns(functools.partial(_signed_in_hashes, state), wake=hub.wake)
    sign_ins, signed_in = hub.sign_ins, token_hash(token)

    async def allowed() -> bool:
        # The stream ends once its sign-in does (sign-out, expiry), checked before it delivers:
        # on the open streams' shared answer while that is fresh (hub.SignIns), else by asking.
        return sign_ins.fresh(signed_in) or await sign_ins.still(signed_in)

    async def events():
        nonlocal last
        sign_ins.open(signed_in)
        try:
            # Its own way back to the present (a new page, Last-Event-ID), then the shared feed.
            while True:
                batch = [sent(e) for e in await read(session_id, last)]
                if not await allowed():
                    return
                for entry in batch:
                    last = entry.seq
                    yield entry.frame
                if len(batch) < 500:
                    break
            feed = hub.join(session_id, last, read, latest)
            try:
                await feed.refresh()  # what was committed between the read and joining
                # Until the sign-in ends; sse_starlette ends it when the client goes away.
                woken = False  # a wake-up with nothing new is the sign-ins' (hub.SignIns)
                while True:
                    new = feed.after(last)
                    if new is None:  # fell behind the feed's buffer: read back on its own
                        new = [sent(e) for e in await read(session_id, last)]
                    if (new or woken) and not await allowed():
                        return
                    for entry in new:
                        last = entry.seq
                        yield entry.frame
                    woken = not new
                    if woken:
                        await feed.wait(last)
            finally:
                hub.leave(feed)
        finally:
            sign_ins.close(signed_in)

    return EventSourceResponse(events(), ping=15)


@router.get("/sessions/{session_id}/timeline", summary="What the dashboard draws")
def get_timeline(session: ClinicianSession, db: DbSession) -> dict:
    return views.session_timeline(db, session, now=utcnow())


@router.get(
    "/sessions/{session_id}/verify",
    response_model=VerifyRead,
    summary="Replay the log and check it gives the stored state exactly",
)
def verify(session: ClinicianSession, db: DbSession) -> dict:
    return service.verify(db, session=session)

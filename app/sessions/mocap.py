"""Motion capture's pose samples for a session: checked, downsampled, logged exactly once."""

from __future__ import annotations

import hashlib
import json
import struct
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any, Literal

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel, Field
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.adaptation.pose import LATE_SECONDS, Pose, Sample, check, downsample
from app.api.deps import DbSession, UnitOfWorkRoute
from app.api.unit_of_work import lean_path
from app.db import utcnow
from app.errors import Conflict
from app.sessions import machines, service
from app.sessions.auth import MocapSession
from app.sessions.machine import SessionStateError
from app.sessions.models import SessionEvent, TherapySession
from app.sessions.router import plain_device_post
from app.sessions.schemas import PoseBatchIn, PoseSampleIn
from app.settings import Settings


class SampleProblem(BaseModel):
    index: int = Field(description="the sample's position in the batch, from 0")
    reason: str = Field(description="what is wrong with it, in words")


class PoseResults(BaseModel):
    batch_id: str = Field(description="the batch's idempotency key")
    status: Literal["accepted", "duplicate", "rejected"] = Field(
        description="'accepted': used now; 'duplicate': used before, nothing added; "
        "'rejected': none used, see reason (e.g. the session is paused)"
    )
    reason: str | None = Field(None, description="why the batch was rejected")
    received: int = Field(description="samples in the batch")
    accepted: int = Field(description="samples that passed the checks")
    points: int = Field(description="5 Hz points kept after downsampling")
    rejected: list[SampleProblem] = Field(description="samples not used, with the reason")
    flagged: list[SampleProblem] = Field(description="samples used, with a warning (gaps)")


def _sample(s: PoseSampleIn) -> Sample:
    h, r = s.human, s.robot
    return Sample(s.t.timestamp(), Pose(h.x, h.y, h.heading), Pose(r.x, r.y, r.heading))


def _digest(samples: list[Sample]) -> str:
    """The batch's samples as the server reads them, hashed: a resent batch has the same."""
    values = [v for s in samples for v in s.to_point()]
    return hashlib.sha256(struct.pack(f"<{len(values)}d", *values)).hexdigest()


def _digest_before(batch: PoseBatchIn) -> str:
    """How batches stored before the faster digest were hashed (a resend must still match)."""
    body = batch.model_dump(mode="json", exclude={"batch_id"})
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _too_late_or_early(
    session: TherapySession, machine: Any, now: datetime, settings: Settings
) -> Callable[[Sample], str | None]:
    """Why a sample cannot count for this session, judged by the session's own times."""
    started = machine.started
    open_since = machine.pose_open_since() - 1e-6 if machine.status == "running" else None
    ahead = now.timestamp() + settings.live_clock_tolerance_seconds
    live = session.clock == "live"

    def reason(s: Sample) -> str | None:
        if started is not None and s.t < started:
            return "it was captured before the session started"
        if open_since is not None and s.t < open_since:
            return (
                f"late: its behaviour closed (frames are taken until {LATE_SECONDS:g} s after "
                "their behaviour's end)"
            )
        if live and s.t > ahead:
            return "ahead of the server's clock: check the capture computer's clock"
        return None

    return reason


def post_pose_samples(
    db: Session, *, session: TherapySession, batch: PoseBatchIn, now: datetime, settings: Settings
) -> dict[str, Any]:
    """Check a batch, downsample it to 5 Hz and feed the points to the session, once."""
    key = f"pose:{batch.batch_id}"
    samples = [_sample(s) for s in batch.samples]
    digest = _digest(samples)
    stored = db.scalar(
        select(SessionEvent).where(
            SessionEvent.session_id == session.id, SessionEvent.idempotency_key == key
        )
    )
    if stored is not None:
        if stored.body_hash not in (digest, _digest_before(batch)):
            raise Conflict(
                f"batch {batch.batch_id!r} was already received with other samples; "
                "a batch_id identifies one batch"
            )
        service.heard(db, session, "mocap", now)
        return {**stored.data["result"], "status": "duplicate"}
    # The session's kept machine (machines.py): a batch does not rebuild the learner.
    machine = service.machine_to_change(session)
    previous = None if machine.last_pose is None else Sample.from_point(machine.last_pose)
    timely, rejected = [], []
    reason_of = _too_late_or_early(session, machine, now, settings)
    for index, s in enumerate(samples):
        reason = reason_of(s)
        if reason is None:
            timely.append((index, s))
        else:
            rejected.append({"index": index, "reason": reason})
    checked = check([s for _, s in timely], previous)
    # The checks number samples within the timely ones: back to the batch's own positions.
    position = [index for index, _ in timely]
    rejected += [{**r, "index": position[r["index"]]} for r in checked.rejected]
    flagged = [{**f, "index": position[f["index"]]} for f in checked.flagged]
    points = downsample(checked.accepted, previous)
    result: dict[str, Any] = {
        "batch_id": batch.batch_id,
        "status": "accepted",
        "reason": None,
        "received": len(samples),
        "accepted": len(checked.accepted),
        "points": len(points),
        "rejected": sorted(rejected, key=lambda r: r["index"]),
        "flagged": flagged,
    }
    entries = []
    if points:  # else nothing new for the session (e.g. a batch inside one 200 ms step)
        # The entry's time: its last point's, or the session's clock if a tick went past it
        # while the behaviour waited for these frames (the log's times never go back).
        at = datetime.fromtimestamp(max(points[-1].t, machine.clock or points[-1].t), UTC)
        data = {
            "batch_id": batch.batch_id,
            "points": [p.to_point() for p in points],
            "result": result,
        }
        try:
            entries = machine.pose(at, data)
        except SessionStateError as exc:
            rejection = {"status": "rejected", "reason": str(exc), "accepted": 0, "points": 0}
            result = {**result, **rejection}
    if entries:
        service.append_entries(
            db, session, machine, entries, now=now, key=key, body_hash=digest, heard="mocap"
        )
    else:  # the machine is as the row stored it (an input that fails leaves it so)
        service.heard(db, session, "mocap", now)
        machines.keep(session, machine)
    return result


router = APIRouter(tags=["sessions"], route_class=UnitOfWorkRoute)


@router.post(
    "/sessions/{session_id}/pose-samples",
    response_model=PoseResults,
    summary="Motion capture's pose samples (mocap token)",
    description="Frames at 60 Hz of the person's and the robot's foreheads; the server keeps "
    "5 Hz and scores each behaviour from them (Mitsunaga 2008, Fig. 1). Samples that cannot "
    "be used are listed with the reason; the rest count. A batch sent again with the same "
    "batch_id and samples is a 'duplicate'; the same batch_id with other samples is refused "
    "(409).",
)
@lean_path(plain_device_post("mocap", PoseBatchIn, lambda *args: post_pose(*args)))
def post_pose(
    body: PoseBatchIn, session: MocapSession, db: DbSession, request: Request
) -> Response:
    # Motion capture is heard (its readiness, robot_status.py): the post writes the time. No
    # WakeStreams: what it logs reaches the streams with the commit (notify.py).
    settings = request.app.state.settings
    result = post_pose_samples(db, session=session, batch=body, now=utcnow(), settings=settings)
    # Serialised here, in the endpoint's thread, as the exercise post's answer is.
    answer = PoseResults.model_validate(result)
    return Response(answer.model_dump_json(), media_type="application/json")

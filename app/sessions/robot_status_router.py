"""The robot's status endpoint: it confirms the command it performs, with its health."""

from __future__ import annotations

from fastapi import APIRouter, Response

from app.api.deps import DbSession, UnitOfWorkRoute
from app.db import utcnow
from app.sessions import robot_status
from app.sessions.auth import RobotSession
from app.sessions.robot_status import RobotStatusIn
from app.sessions.router import WakeStreams

router = APIRouter(tags=["sessions"], route_class=UnitOfWorkRoute)


@router.post(
    "/sessions/{session_id}/robot-status",
    status_code=204,
    summary="The robot reports the command it performs and its health (robot token)",
    description="Send it every few seconds, and at once when the command or the health "
    "changes: the dashboard shows the robot 'missing' after 15 s without one. The log keeps "
    "a `robot_status` entry when the report changes, and every 30 s otherwise.",
)
def post_robot_status(
    body: RobotStatusIn, session: RobotSession, db: DbSession, wake: WakeStreams
) -> Response:
    if robot_status.report(db, session=session, body=body, now=utcnow()):
        wake(session.id)
    return Response(status_code=204)

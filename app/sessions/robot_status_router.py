"""The robot's status endpoint: it confirms the command it performs, with its health."""

from __future__ import annotations

from fastapi import APIRouter, BackgroundTasks, Request, Response

from app.api.deps import DbSession, UnitOfWorkRoute
from app.db import utcnow
from app.sessions import robot_status, service
from app.sessions.robot_status import RobotStatusIn
from app.sessions.router import DeviceToken, SessionId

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
    session_id: SessionId,
    body: RobotStatusIn,
    credentials: DeviceToken,
    db: DbSession,
    request: Request,
    background: BackgroundTasks,
) -> Response:
    token = credentials.credentials if credentials else None
    session = service.session_for_device(
        db, session_id=session_id, token=token, device="robot", lock=True
    )
    if robot_status.report(db, session=session, body=body, now=utcnow()):
        # Background tasks run after the response, so after the commit: streams read it.
        background.add_task(request.app.state.hub.notify, session_id)
    return Response(status_code=204)

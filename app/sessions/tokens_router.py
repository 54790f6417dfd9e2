"""Device tokens: the session's clinician issues a new one or revokes it (sessions/tokens.py)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Request
from pydantic import BaseModel, Field

from app.api.deps import DbSession, UnitOfWorkRoute
from app.audit.service import record
from app.audit.web import client_of
from app.sessions import tokens
from app.sessions.auth import ManagedSession, SessionClinician
from app.sessions.tokens import Device

router = APIRouter(tags=["sessions"], route_class=UnitOfWorkRoute)
DeviceName = Annotated[Device, Path(description="whose token: 'scale', 'robot' or 'mocap'")]


class DeviceTokenIssued(BaseModel):
    device: Device = Field(description="whose token this is")
    token: str = Field(description="the new token, shown only here; the old one is refused")
    detail: str = Field(description="what must change on the device's side")


class DeviceTokenRevoked(BaseModel):
    device: Device = Field(description="whose token was revoked")
    detail: str = Field(description="what follows: the device is refused until a new token")


def _audit(db, request: Request, actor: str, action: str, session_id: int, device: str) -> None:
    """Who changed which device's access: in the request's transaction, with the change."""
    record(
        db,
        actor=actor,
        action=action,
        target=f"session:{session_id}",
        client=client_of(request),
        detail={"device": device},
    )


@router.post(
    "/sessions/{session_id}/device-tokens/{device}",
    response_model=DeviceTokenIssued,
    summary="Issue a new token for one of the session's devices; the old one stops working",
    description="For a lost or leaked token, also while the session runs: the device is "
    "refused (403, as for any wrong token) until it is configured with the new one. Shown "
    "only in this answer. A finished or aborted session's tokens have expired (409).",
)
def reissue_device_token(
    session: ManagedSession,
    device: DeviceName,
    clinician: SessionClinician,
    request: Request,
    db: DbSession,
) -> dict:
    token = tokens.reissue(db, session=session, device=device)
    _audit(db, request, clinician.username, "device_token.reissue", session.id, device)
    return {"device": device, "token": token, "detail": tokens.reissued_message(device)}


@router.delete(
    "/sessions/{session_id}/device-tokens/{device}",
    response_model=DeviceTokenRevoked,
    summary="Revoke one of the session's device tokens without a new one",
    description="The device is refused (403) from now on, until a new token is issued.",
)
def revoke_device_token(
    session: ManagedSession,
    device: DeviceName,
    clinician: SessionClinician,
    request: Request,
    db: DbSession,
) -> dict:
    tokens.revoke(db, session=session, device=device)
    _audit(db, request, clinician.username, "device_token.revoke", session.id, device)
    return {"device": device, "detail": tokens.revoked_message(device)}

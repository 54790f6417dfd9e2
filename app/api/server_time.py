"""The server's clock, for devices that must stamp their events in the server's time."""

from __future__ import annotations

from datetime import datetime

from fastapi import APIRouter
from pydantic import BaseModel, Field

from app.db import utcnow

router = APIRouter(tags=["health"])


class ServerTime(BaseModel):
    now: datetime = Field(description="the server's clock, UTC, to the microsecond")


@router.get(
    "/time",
    response_model=ServerTime,
    summary="The server's clock (no sign-in)",
    description="A scale bridge measures its offset from the server with it (the midpoint of "
    "the round trip) and stamps its events in the server's time, whatever its own clock says. "
    "The Date header of every answer says the same to the second.",
)
def server_time() -> dict[str, datetime]:
    return {"now": utcnow()}

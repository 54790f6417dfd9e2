"""The server's clock, for devices that must stamp their events in the server's time."""

from __future__ import annotations

from datetime import datetime

from fastapi import APIRouter
from pydantic import BaseModel, Field

from app.accounts.auth import Anyone
from app.api.deps import SettingsDep
from app.db import utcnow

router = APIRouter(tags=["health"])


class ServerTime(BaseModel):
    now: datetime = Field(description="the server's clock, UTC, to the microsecond")
    timezone: str = Field(
        description="the clinic's time zone (IANA name, ATTUNE_TIMEZONE) in which the "
        "dashboard and reports show times",
        examples=["Europe/Paris"],
    )


@router.get(
    "/time",
    response_model=ServerTime,
    summary="The server's clock and the clinic's time zone (no sign-in)",
    description="A scale bridge measures its offset from the server with it (the midpoint of "
    "the round trip) and stamps its events in the server's time, whatever its own clock says. "
    "The Date header of every answer says the same to the second. The dashboard shows times "
    "in `timezone` and labels them with it.",
    dependencies=[Anyone],
)
def server_time(settings: SettingsDep) -> dict[str, object]:
    return {"now": utcnow(), "timezone": settings.timezone}

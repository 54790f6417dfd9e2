"""What the audit API gives: entries of the chain, and whether the chain is intact."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class AuditEntryRead(BaseModel):
    """One entry of the audit log."""

    model_config = ConfigDict(from_attributes=True)

    seq: int = Field(description="the entry's place in the chain, from 1")
    at: datetime = Field(description="when the server recorded it (UTC)")
    actor: str = Field(description="who: a username, `cli`, or for a failed sign-in the name tried")
    action: str = Field(description="what, e.g. `sign_in`, `patient.read`, `session.override`")
    target: str | None = Field(description="what it was done to, e.g. `session:12`")
    outcome: str = Field(description="`ok`, `failed` or `refused`")
    client: str | None = Field(description="the address the request came from")
    detail: dict[str, Any] = Field(description="a few facts about it; never a password")
    prev_hash: str = Field(description="the hash of the entry before (64 zeros for the first)")
    hash: str = Field(description="SHA-256 over this entry's canonical JSON, prev_hash included")


class AuditPage(BaseModel):
    """Entries newest first, and the cursor for the next (older) page."""

    items: list[AuditEntryRead] = Field(description="the entries, newest first")
    next_cursor: int | None = Field(
        description="pass as `cursor` for older entries; none left if null"
    )


class AuditVerdict(BaseModel):
    """The result of walking the whole chain from its first entry."""

    entries: int = Field(description="how many entries were checked and held")
    intact: bool = Field(description="whether every entry is there, unaltered, in order")
    broken_at: int | None = Field(description="the first seq that is missing or altered")
    reason: str | None = Field(description="what is wrong at broken_at")
    head: str = Field(description="the last good entry's hash: note it to detect a cut tail later")

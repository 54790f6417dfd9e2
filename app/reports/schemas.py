"""What the report endpoints take and give, and the shape of a session export file."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import AwareDatetime, BaseModel, ConfigDict, Field

from app.patients.schemas import CODE
from app.reports.formats import FORMATS
from app.sessions.machine import STATUSES

# The API's format enum, from the registry (a Literal keeps the 422 listing every format).
ReportFormat = Literal[tuple(FORMATS)]  # type: ignore[valid-type]


class ReportFormatRead(BaseModel):
    name: str = Field(description="the format's name, as GET .../report?format= takes it")
    label: str = Field(description="the format as a clinician reads it, for a link or a menu")
    media_type: str = Field(description="the file's Content-Type")
    extension: str = Field(description="the file name's ending, without the dot")
    inline: bool = Field(
        description="true: the browser shows it in its tab; false: it is saved as a file"
    )


class ReportFormatList(BaseModel):
    items: list[ReportFormatRead] = Field(description="every export format, in menu order")


class ExportRecordRead(BaseModel):
    id: int = Field(description="the record's id")
    created_at: datetime = Field(description="when the export (or import) was made (UTC)")
    clinician_id: int | None = Field(
        description="the clinician who exported, or for whom a session was imported; null for "
        "a study export from the command line"
    )
    via: Literal["api", "cli"] = Field(description="through the API or the command line")
    system_user: str | None = Field(description="the account that ran a command-line export")
    kind: str = Field(description="'session report', 'study export' or 'session import'")
    format: str = Field(description="the format: " + ", ".join(FORMATS))
    session_ids: list[int] = Field(description="the sessions it holds")
    patient_ids: list[int] = Field(description="the patients it holds")
    details: dict[str, Any] = Field(description="the file name; for an import, its source")


# --- a session export file, as `attune session import` reads it ----------------------------

Lenient = ConfigDict(extra="ignore")


class PatientIn(BaseModel):
    model_config = Lenient

    code: str = Field(pattern=CODE.pattern)
    birth_year: int | None = None


class IntakeIn(BaseModel):
    model_config = Lenient

    instrument: str
    version: str
    answers: list[int] | None
    scores: dict[str, int | float]
    extraversion: float
    threshold: float
    personality: Literal["extrovert", "introvert"]
    flags: list[dict[str, Any]]
    created_at: AwareDatetime


class SessionIn(BaseModel):
    model_config = Lenient

    id: int
    protocol: str
    learner: str
    clock: Literal["live", "simulated"]
    personality: Literal["extrovert", "introvert"]
    status: Literal[STATUSES]  # type: ignore[valid-type]
    settings: dict[str, Any]
    seed: int
    created_at: AwareDatetime
    updated_at: AwareDatetime
    exercise_total: int = Field(ge=0)
    last_seq: int = Field(ge=1)


class EventIn(BaseModel):
    model_config = Lenient

    seq: int = Field(ge=1)
    type: str = Field(min_length=1, max_length=32)
    at: AwareDatetime
    recorded_at: AwareDatetime | None = None
    data: dict[str, Any]
    idempotency_key: str | None = Field(None, max_length=128)
    body_hash: str | None = Field(None, max_length=64)


class SessionExportIn(BaseModel):
    """A session export (format=json), schema_version 1; derived parts are not read."""

    model_config = Lenient

    schema_version: Literal[1]
    kind: Literal["attune-session-export"]
    exported_at: AwareDatetime | None = None
    attune_version: str | None = None
    patient: PatientIn
    intake: IntakeIn
    session: SessionIn
    events: list[EventIn] = Field(min_length=1)
    state: dict[str, Any]

"""What the intake API takes and gives: instruments to show, answers or scores in, results out."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema

from app.intake.instruments import INSTRUMENTS

Personality = Literal["extrovert", "introvert"]

# The instruments module checks these values itself and says exactly which answer or scale is
# wrong, so they reach it as sent; WithJsonSchema still documents what they should be.
RawScores = Annotated[
    Any,
    WithJsonSchema(
        {
            "type": "object",
            "additionalProperties": {"type": "integer"},
            "example": {"E": 19, "N": 8, "L": 2},
        }
    ),
]
RawAnswers = Annotated[
    Any,
    WithJsonSchema({"type": "array", "items": {"type": "integer", "minimum": 1, "maximum": 5}}),
]
RawThreshold = Annotated[Any, WithJsonSchema({"type": "number"})]


class ItemRead(BaseModel):
    """One questionnaire statement."""

    number: int = Field(description="the item's number, from 1; answers are in this order")
    text: str = Field(description="the statement the patient rates")
    keyed: Literal["+", "-"] = Field(
        description="`+` scores as answered, `-` is reversed (6 - answer)"
    )


class ResponseRead(BaseModel):
    """One answer a questionnaire item takes."""

    value: int = Field(description="the number to send as the answer")
    label: str = Field(description="what to show the patient for this answer")


class ScaleRead(BaseModel):
    """One scale score typed in from a scored paper form."""

    key: str = Field(description="the key to send in `scores`, e.g. `E`")
    title: str = Field(description="the scale's name")
    minimum: int = Field(description="the lowest score")
    maximum: int = Field(description="the highest score")


class InstrumentRead(BaseModel):
    """Everything a UI needs to show an instrument and send its intake."""

    name: str = Field(description="the name to send as `instrument`")
    version: str = Field(description="the instrument's version, stored with each intake")
    title: str = Field(description="the instrument's full title")
    citation: str = Field(description="where the instrument comes from")
    instructions: str = Field(description="what to tell the patient or clinician")
    caveats: list[str] = Field(description="what the result does and does not mean")
    kind: Literal["questionnaire", "scale-scores"] = Field(
        description="`questionnaire`: send `answers` to the items; "
        "`scale-scores`: send `scores` for the scales"
    )
    items: list[ItemRead] = Field(description="the statements, in order (questionnaires)")
    responses: list[ResponseRead] = Field(description="the answers each item takes")
    scales: list[ScaleRead] = Field(description="the scale scores to type in (scale-scores)")
    minimum: int = Field(description="the lowest extraversion score")
    maximum: int = Field(description="the highest extraversion score")
    midpoint: float = Field(description="halfway between minimum and maximum")
    default_threshold: float = Field(
        description="the instrument's own extrovert cut-off; the server's EPI cut-off is a setting"
    )


class IntakeCreate(BaseModel):
    """An intake: scale scores for the EPI, or answers to a questionnaire's items."""

    model_config = ConfigDict(extra="forbid")

    instrument: str = Field(
        description="the instrument's name, as listed by `GET /api/instruments`",
        json_schema_extra={"enum": list(INSTRUMENTS)},
        examples=["epi"],
    )
    scores: RawScores = Field(
        None,
        description="EPI only: the whole-number scale scores E (0-24), N (0-24) and L (0-9) "
        "from the scored paper form",
    )
    answers: RawAnswers = Field(
        None,
        description="questionnaires only: one answer per item, in item order, each 1-5",
    )
    threshold: RawThreshold = Field(
        None,
        description="the extraversion score from which the patient counts as an extrovert; "
        "default: the server's setting for the EPI, the scale midpoint for questionnaires",
    )


class FlagRead(BaseModel):
    """A warning about an intake's quality."""

    code: str = Field(description="what kind of warning, e.g. `lie_scale_high`")
    message: str = Field(description="the warning, for the clinician")


class IntakeRead(BaseModel):
    """A scored intake as stored."""

    model_config = ConfigDict(from_attributes=True)

    id: int = Field(description="the intake's id")
    patient_id: int = Field(description="the patient it belongs to")
    instrument: str = Field(description="the instrument's name")
    version: str = Field(description="the instrument's version when it was scored")
    scores: dict[str, int | float] = Field(
        description="EPI: E, N and L as entered; questionnaires: the `extraversion` sum"
    )
    extraversion: float = Field(description="the extraversion score that decides personality")
    threshold: float = Field(description="the cut-off used: at or above it is extrovert")
    personality: Personality = Field(description="the robot's starting interaction style")
    flags: list[FlagRead] = Field(description="quality warnings, e.g. a high EPI Lie score")
    answers: list[int] | None = Field(description="the answers as given; null for the EPI")
    created_at: datetime = Field(description="when the intake was recorded (UTC)")

"""What the patients API takes and gives: a clinic code and a birth year, never a name."""

from __future__ import annotations

import re
from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_core import PydanticCustomError

from app.db import utcnow

CODE = re.compile(r"^[A-Za-z0-9._-]{1,32}$")
CODE_RULE = "1-32 characters: letters, digits, '-', '_' or '.'"
FIRST_BIRTH_YEAR = 1900


class PatientCreate(BaseModel):
    """A new patient, known to Attune only by a pseudonymous clinic code."""

    model_config = ConfigDict(extra="forbid")

    code: str = Field(
        description=f"the clinic's pseudonymous code for the patient, {CODE_RULE}; "
        "surrounding spaces are stripped. Never a name.",
        examples=["P-0012"],
        json_schema_extra={"pattern": CODE.pattern, "maxLength": 32},
    )
    birth_year: int | None = Field(
        None,
        description=f"the year of birth, {FIRST_BIRTH_YEAR} to the current year; optional",
        examples=[1957],
        json_schema_extra={"minimum": FIRST_BIRTH_YEAR},
    )

    @field_validator("code")
    @classmethod
    def _code(cls, value: str) -> str:
        value = value.strip()
        if not CODE.fullmatch(value):
            # Not echoed: someone may have typed a name into the code field.
            raise PydanticCustomError("patient_code", f"Code must be {CODE_RULE}")
        return value

    @field_validator("birth_year")
    @classmethod
    def _birth_year(cls, value: int | None) -> int | None:
        # The upper bound moves every New Year, so it cannot be a constant in the schema.
        this_year = utcnow().year
        if value is not None and not FIRST_BIRTH_YEAR <= value <= this_year:
            raise PydanticCustomError(
                "birth_year_range",
                f"Birth year must be between {FIRST_BIRTH_YEAR} and {this_year} (got {value})",
            )
        return value


class PatientRead(BaseModel):
    """A patient and the personality of their latest intake."""

    id: int = Field(description="the patient's id")
    code: str = Field(description="the clinic's pseudonymous code for the patient")
    birth_year: int | None = Field(description="the year of birth, if recorded")
    clinician_id: int = Field(description="the clinician who registered the patient")
    created_at: datetime = Field(description="when the patient was registered (UTC)")
    personality: str | None = Field(
        description="`extrovert` or `introvert` from the latest intake; null before the first"
    )

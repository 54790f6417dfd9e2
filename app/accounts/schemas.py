"""What the accounts API takes and gives: sign-in tokens and clinicians, never a password."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Role = Literal["admin", "clinician", "researcher"]  # app.accounts.models.ROLES


class TokenRead(BaseModel):
    """A new sign-in token; the same token is also set as an HttpOnly cookie."""

    access_token: str = Field(
        description="the bearer token: send it as `Authorization: Bearer <token>`"
    )
    token_type: Literal["bearer"] = Field("bearer", description="always `bearer` (OAuth2)")
    expires_at: datetime = Field(description="when the token stops working (UTC); sign in again")
    connection_warning: str | None = Field(
        None,
        description="set when the browser will not keep the Secure-only cookie (plain http:// "
        "from another computer): what to tell the person at the tablet",
    )


class MeRead(BaseModel):
    """The signed-in clinician."""

    model_config = ConfigDict(from_attributes=True)

    id: int = Field(description="the clinician's id")
    username: str = Field(description="the name the clinician signs in with")
    role: Role = Field(
        description="`admin` manages accounts and sees every patient; `clinician` their own "
        "patients; `researcher` only the pseudonymous study data"
    )
    totp: bool = Field(description="whether sign-in also asks for an authenticator code")


class ClinicianCreate(BaseModel):
    """A new clinician's account, created by an admin."""

    model_config = ConfigDict(extra="forbid")

    username: str = Field(
        description="2-64 characters: lowercase letters, digits, '.', '_' or '-', "
        "starting with a letter or digit",
        examples=["dr.lee"],
    )
    # The upper bound keeps a huge body from costing a long argon2 hash.
    password: str = Field(
        max_length=256, description="at least 8 characters; stored only as an argon2 hash"
    )
    role: Role = Field(
        "clinician",
        description="`clinician` sees their own patients; `admin` also manages accounts "
        "and sees every patient; `researcher` reads only the pseudonymous study data "
        "(the study view and export), and changes nothing",
    )


class ClinicianRead(BaseModel):
    """A clinician's account, without the password or its hash."""

    model_config = ConfigDict(from_attributes=True)

    id: int = Field(description="the clinician's id")
    username: str = Field(description="the name the clinician signs in with")
    role: Role = Field(description="`admin`, `clinician` or `researcher`")
    totp: bool = Field(description="whether sign-in also asks for an authenticator code")
    created_at: datetime = Field(description="when the account was created (UTC)")


# The upper bounds keep a huge body from costing a long argon2 hash.
NewPassword = Field(
    max_length=256, description="at least 8 characters; stored only as an argon2 hash"
)


class PasswordChange(BaseModel):
    """The signed-in clinician's current password and the new one."""

    model_config = ConfigDict(extra="forbid")

    current_password: str = Field(max_length=256, description="the password signed in with")
    new_password: str = NewPassword


class PasswordReset(BaseModel):
    """An admin's new password for another account."""

    model_config = ConfigDict(extra="forbid")

    password: str = NewPassword


class TotpEnrolment(BaseModel):
    """A secret to put in an authenticator app; it counts once a code is confirmed."""

    secret: str = Field(description="the base32 secret, to type into the app")
    otpauth_uri: str = Field(description="the same as an otpauth:// URI (what a QR code holds)")


class TotpCode(BaseModel):
    """A 6-digit code from the authenticator app."""

    model_config = ConfigDict(extra="forbid")

    code: str = Field(max_length=16, description="the 6 digits the app shows now")


class TotpDisable(BaseModel):
    """Turning the second factor off takes the password and a current code."""

    model_config = ConfigDict(extra="forbid")

    password: str = Field(max_length=256, description="the account's password")
    code: str = Field(max_length=16, description="the 6 digits the app shows now")

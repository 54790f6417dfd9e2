"""Accounts (admins, clinicians, researchers) and their sign-in tokens."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import ForeignKey, Index, String
from sqlalchemy.orm import Mapped, mapped_column

from app.accounts.roles import ROLES as ROLES  # re-exported: the service reads it here
from app.db import Base, UTCDateTime, utcnow


class Clinician(Base):
    __tablename__ = "clinician"

    id: Mapped[int] = mapped_column(primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    role: Mapped[str] = mapped_column(String(16), default="clinician")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    # RFC 6238 TOTP: the confirmed secret (base32), one being enrolled, the last step used.
    totp_secret: Mapped[str | None] = mapped_column(String(64))
    totp_pending: Mapped[str | None] = mapped_column(String(64))
    totp_last_step: Mapped[int | None] = mapped_column()

    @property
    def is_admin(self) -> bool:
        return self.role == "admin"

    @property
    def totp(self) -> bool:
        return self.totp_secret is not None

    @property
    def is_researcher(self) -> bool:
        return self.role == "researcher"


class AccessToken(Base):
    """A signed-in clinician's bearer token, stored as its SHA-256 only."""

    __tablename__ = "access_token"

    id: Mapped[int] = mapped_column(primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    clinician_id: Mapped[int] = mapped_column(ForeignKey("clinician.id", ondelete="CASCADE"))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(UTCDateTime)


class SignInFailure(Base):
    """One failed sign-in, counted per account and per client by every server process."""

    __tablename__ = "sign_in_failure"

    id: Mapped[int] = mapped_column(primary_key=True)
    scope: Mapped[str] = mapped_column(String(8))  # "account" or "client"
    # The SHA-256 of the username or address: bounded, and safe for any bytes a client sends.
    key: Mapped[str] = mapped_column(String(64))
    at: Mapped[datetime] = mapped_column(UTCDateTime)

    __table_args__ = (Index("ix_sign_in_failure_scope_key_at", "scope", "key", "at"),)

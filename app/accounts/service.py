"""Clinicians' accounts: passwords (argon2), sign-in tokens (stored as SHA-256)."""

from __future__ import annotations

import hashlib
import re
import secrets
from datetime import datetime, timedelta

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerifyMismatchError
from sqlalchemy import delete, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.accounts.models import ROLES, AccessToken, Clinician
from app.errors import Conflict, Forbidden, Invalid, Unauthorized

USERNAME = re.compile(r"^[a-z0-9][a-z0-9._-]{1,63}$")
MIN_PASSWORD = 8
_hasher = PasswordHasher()


def token_hash(token: str) -> str:
    """Tokens are random and long, so a plain SHA-256 is enough to store them safely."""
    return hashlib.sha256(token.encode()).hexdigest()


def new_token() -> str:
    return secrets.token_urlsafe(32)


def require_admin(clinician: Clinician, *, to: str) -> None:
    """Refuse a clinician who is not an admin, naming what only an admin can do."""
    if not clinician.is_admin:
        raise Forbidden(f"only an admin can {to}")


def list_clinicians(db: Session) -> list[Clinician]:
    """Every account, oldest first."""
    return list(db.scalars(select(Clinician).order_by(Clinician.id)))


def create_clinician(db: Session, *, username: str, password: str, role: str) -> Clinician:
    if not USERNAME.match(username):
        raise Invalid(
            "username must be 2-64 characters: lowercase letters, digits, '.', '_' or '-', "
            "starting with a letter or digit"
        )
    if role not in ROLES:
        raise Invalid(f"role must be one of {', '.join(ROLES)}, not {role!r}")
    if len(password) < MIN_PASSWORD:
        raise Invalid(f"password must be at least {MIN_PASSWORD} characters")
    if db.scalar(select(Clinician).where(Clinician.username == username)) is not None:
        raise Conflict(f"username {username!r} is taken")
    clinician = Clinician(username=username, password_hash=_hasher.hash(password), role=role)
    db.add(clinician)
    try:
        db.flush()
    except IntegrityError:
        # Another request took the name between the check above and this insert.
        raise Conflict(f"username {username!r} is taken") from None
    return clinician


def sign_in(
    db: Session, *, username: str, password: str, now: datetime, hours: float
) -> tuple[str, AccessToken]:
    """A new bearer token for the right username and password."""
    clinician = db.scalar(select(Clinician).where(Clinician.username == username))
    try:
        if clinician is None:
            raise VerifyMismatchError
        _hasher.verify(clinician.password_hash, password)
    except (VerifyMismatchError, InvalidHashError):
        raise Unauthorized("wrong username or password") from None
    db.execute(delete(AccessToken).where(AccessToken.expires_at < now))
    token = new_token()
    access = AccessToken(
        token_hash=token_hash(token),
        clinician_id=clinician.id,
        created_at=now,
        expires_at=now + timedelta(hours=hours),
    )
    db.add(access)
    db.flush()
    return token, access


def clinician_for_token(db: Session, *, token: str, now: datetime) -> Clinician:
    access = db.scalar(select(AccessToken).where(AccessToken.token_hash == token_hash(token)))
    if access is None:
        raise Unauthorized("the sign-in token is not valid; sign in again")
    if access.expires_at <= now:
        raise Unauthorized("the sign-in token has expired; sign in again")
    clinician = db.get(Clinician, access.clinician_id)
    assert clinician is not None
    return clinician


def sign_out(db: Session, *, token: str) -> None:
    """Revoke a sign-in token, so that neither the header nor the cookie works again."""
    db.execute(delete(AccessToken).where(AccessToken.token_hash == token_hash(token)))

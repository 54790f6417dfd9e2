"""Clinicians' accounts: passwords (argon2), sign-in tokens (stored as SHA-256)."""

from __future__ import annotations

import functools
import hashlib
import os
import re
import secrets
import threading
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
# Argon2 is meant to be costly: a few at a time, so a sign-in flood leaves CPU for the rest.
_hashing = threading.BoundedSemaphore(max(1, (os.cpu_count() or 2) // 2))


@functools.cache
def _dummy_hash(hasher: PasswordHasher) -> str:
    """What an unknown username's password is checked against, so it costs as much."""
    return hasher.hash(secrets.token_urlsafe(16))


def _password_matches(password_hash: str | None, password: str) -> bool:
    with _hashing:
        try:
            return _hasher.verify(password_hash or _dummy_hash(_hasher), password) and bool(
                password_hash
            )
        except (VerifyMismatchError, InvalidHashError):
            return False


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
    with _hashing:
        password_hash = _hasher.hash(password)
    clinician = Clinician(username=username, password_hash=password_hash, role=role)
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
    """A new bearer token for the right username and password.

    An unknown username (or one no account could have, such as one with a NUL byte) costs
    the same argon2 check as a known one: the answer's timing does not tell them apart.
    """
    clinician = None
    if USERNAME.fullmatch(username):
        clinician = db.scalar(select(Clinician).where(Clinician.username == username))
    if not _password_matches(clinician.password_hash if clinician else None, password):
        raise Unauthorized("wrong username or password")
    assert clinician is not None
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


def signed_in_hashes(db: Session, *, hashes: list[str], now: datetime) -> set[str]:
    """Which token hashes still sign someone in (clinician_for_token's rule), in one query."""
    query = select(AccessToken.token_hash, AccessToken.expires_at).where(
        AccessToken.token_hash.in_(hashes)
    )
    return {hash for hash, expires_at in db.execute(query) if expires_at > now}

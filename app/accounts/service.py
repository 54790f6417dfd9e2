"""Clinicians' accounts: passwords (argon2), second factors (TOTP), sign-in tokens (SHA-256)."""

from __future__ import annotations

import hashlib
import re
import secrets
from datetime import datetime, timedelta

from sqlalchemy import delete, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.accounts import totp
from app.accounts.models import ROLES, AccessToken, Clinician
from app.accounts.passwords import HashCost, hash_password, password_matches
from app.errors import Conflict, Forbidden, Invalid, NotFound, Unauthorized

# Session.info: this transaction ends sign-ins; once it commits, this worker's open streams
# re-check theirs before they send anything more (app/sessions/notify.py).
SIGNED_OUT = "attune_signed_out"
USERNAME = re.compile(r"^[a-z0-9][a-z0-9._-]{1,63}$")
MIN_PASSWORD = 8


class WrongSignIn(Unauthorized):
    """A sign-in refused; ``reason`` says why for the audit log, the message never does."""

    def __init__(self, reason: str) -> None:
        super().__init__("wrong username or password")
        self.reason = reason


class CodeNeeded(Unauthorized):
    """The password was right, but the account also asks for its authenticator's code."""

    def __init__(self) -> None:
        super().__init__("this account also needs the 6-digit code from its authenticator app")


class WrongCode(Unauthorized):
    """The second factor's code was wrong, or already used."""

    def __init__(self, reason: str) -> None:
        super().__init__("wrong or already used authenticator code")
        self.reason = reason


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


def get_clinician(db: Session, clinician_id: int) -> Clinician:
    clinician = db.get(Clinician, clinician_id)
    if clinician is None:
        raise NotFound(f"there is no clinician {clinician_id}")
    return clinician


def by_username(db: Session, username: str) -> Clinician:
    clinician = db.scalar(select(Clinician).where(Clinician.username == username))
    if clinician is None:
        raise NotFound(f"there is no clinician {username!r}")
    return clinician


def _check_new_password(password: str) -> None:
    if len(password) < MIN_PASSWORD:
        raise Invalid(f"password must be at least {MIN_PASSWORD} characters")


def create_clinician(
    db: Session, *, username: str, password: str, role: str, hash_cost: HashCost | None = None
) -> Clinician:
    if not USERNAME.match(username):
        raise Invalid(
            "username must be 2-64 characters: lowercase letters, digits, '.', '_' or '-', "
            "starting with a letter or digit"
        )
    if role not in ROLES:
        raise Invalid(f"role must be one of {', '.join(ROLES)}, not {role!r}")
    _check_new_password(password)
    if db.scalar(select(Clinician).where(Clinician.username == username)) is not None:
        raise Conflict(f"username {username!r} is taken")
    password_hash = hash_password(password, cost=hash_cost)
    clinician = Clinician(username=username, password_hash=password_hash, role=role)
    db.add(clinician)
    try:
        db.flush()
    except IntegrityError:
        # Another request took the name between the check above and this insert.
        raise Conflict(f"username {username!r} is taken") from None
    return clinician


def _check_code(clinician: Clinician, code: str | None, *, now: datetime) -> None:
    """Accept the account's current TOTP code once; a second use of it is refused (replay)."""
    assert clinician.totp_secret is not None
    if not code:
        raise CodeNeeded()
    step = totp.matching_step(clinician.totp_secret, code, now=now)
    if step is None:
        raise WrongCode("wrong code")
    if clinician.totp_last_step is not None and step <= clinician.totp_last_step:
        raise WrongCode("code already used")
    clinician.totp_last_step = step


def sign_in(
    db: Session,
    *,
    username: str,
    password: str,
    now: datetime,
    hours: float,
    code: str | None = None,
    hash_cost: HashCost | None = None,
) -> tuple[str, AccessToken, Clinician]:
    """A new bearer token for the right username, password and (if enrolled) TOTP code.

    An unknown username (or one no account could have, such as one with a NUL byte) costs
    the same argon2 check as a known one: the answer's timing does not tell them apart.
    """
    clinician = None
    if USERNAME.fullmatch(username):
        clinician = db.scalar(select(Clinician).where(Clinician.username == username))
    if not password_matches(
        clinician.password_hash if clinician else None, password, cost=hash_cost
    ):
        raise WrongSignIn("unknown username" if clinician is None else "wrong password")
    assert clinician is not None
    if clinician.totp_secret is not None:
        _check_code(clinician, code, now=now)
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
    return token, access, clinician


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
    db.info[SIGNED_OUT] = True


def _revoke_tokens(db: Session, clinician: Clinician, *, keep: str | None = None) -> None:
    query = delete(AccessToken).where(AccessToken.clinician_id == clinician.id)
    if keep is not None:
        query = query.where(AccessToken.token_hash != token_hash(keep))
    db.execute(query)
    db.info[SIGNED_OUT] = True


class WrongPassword(Forbidden):
    """The signed-in clinician's current password, asked again, was wrong."""

    def __init__(self) -> None:
        super().__init__("the current password is wrong")


def confirm_password(clinician: Clinician, password: str, *, hash_cost: HashCost | None) -> None:
    """Refuse unless ``password`` is the clinician's (asked again before changing security)."""
    if not password_matches(clinician.password_hash, password, cost=hash_cost):
        raise WrongPassword()


def change_password(
    db: Session,
    *,
    clinician: Clinician,
    current: str,
    new: str,
    token: str,
    hash_cost: HashCost | None = None,
) -> None:
    """Set a new password; every other sign-in of the account ends (ASVS 5.0 V7.4.3)."""
    confirm_password(clinician, current, hash_cost=hash_cost)
    _check_new_password(new)
    clinician.password_hash = hash_password(new, cost=hash_cost)
    _revoke_tokens(db, clinician, keep=token)


def reset_password(
    db: Session, *, clinician: Clinician, new: str, hash_cost: HashCost | None = None
) -> None:
    """An admin's (or the CLI's) reset: a new password, and every sign-in of the account ends."""
    _check_new_password(new)
    clinician.password_hash = hash_password(new, cost=hash_cost)
    _revoke_tokens(db, clinician)


def start_totp(clinician: Clinician) -> tuple[str, str]:
    """A new secret waiting for its first code: (secret, otpauth:// URI for the app)."""
    if clinician.totp_secret is not None:
        raise Conflict("the authenticator is already on; turn it off first to enrol another")
    clinician.totp_pending = totp.new_secret()
    return clinician.totp_pending, totp.uri(clinician.totp_pending, username=clinician.username)


def confirm_totp(clinician: Clinician, code: str, *, now: datetime) -> None:
    """The first right code turns the second factor on: from now on sign-in asks for it."""
    if clinician.totp_pending is None:
        raise Conflict("no authenticator is being enrolled: start with POST /api/auth/totp")
    step = totp.matching_step(clinician.totp_pending, code, now=now)
    if step is None:
        raise Invalid("the code does not match: check the phone's clock and try the next code")
    clinician.totp_secret, clinician.totp_pending = clinician.totp_pending, None
    clinician.totp_last_step = step


def disable_totp(
    clinician: Clinician, *, password: str, code: str, now: datetime, hash_cost: HashCost | None
) -> None:
    """Turn the second factor off: the password and a current code, both."""
    if clinician.totp_secret is None:
        raise Conflict("the authenticator is not on")
    confirm_password(clinician, password, hash_cost=hash_cost)
    try:
        _check_code(clinician, code, now=now)
    except Unauthorized:
        raise Forbidden("the authenticator code is wrong or already used") from None
    remove_totp(clinician)


def remove_totp(clinician: Clinician) -> None:
    """An admin's recovery for a lost phone: the account signs in with its password alone."""
    clinician.totp_secret = clinician.totp_pending = clinician.totp_last_step = None


def signed_in_hashes(db: Session, *, hashes: list[str], now: datetime) -> set[str]:
    """Which token hashes still sign someone in (clinician_for_token's rule), in one query."""
    query = select(AccessToken.token_hash, AccessToken.expires_at).where(
        AccessToken.token_hash.in_(hashes)
    )
    return {hash for hash, expires_at in db.execute(query) if expires_at > now}

"""Signing in and out, the clinicians' accounts, their passwords and second factors."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Form, Request, Response, status
from fastapi.responses import JSONResponse
from fastapi.security import OAuth2PasswordRequestForm

from app.accounts import service, throttle
from app.accounts.auth import AccountCreator, AccountLister, Anyone, SignedIn, admin_only
from app.accounts.models import Clinician
from app.accounts.schemas import (
    ClinicianCreate,
    ClinicianRead,
    MeRead,
    PasswordChange,
    PasswordReset,
    TokenRead,
    TotpCode,
    TotpDisable,
    TotpEnrolment,
)
from app.api.deps import (
    TOKEN_COOKIE,
    DbSession,
    SettingsDep,
    SignInToken,
    UnitOfWorkRoute,
)
from app.api.ids import id_in_path
from app.audit.service import FAILED, REFUSED, record
from app.audit.web import client_of
from app.db import utcnow
from app.security.plain_http import lost_sign_in_warning

router = APIRouter(tags=["accounts"], route_class=UnitOfWorkRoute)
ClinicianId = id_in_path("clinician")

UNAUTHORIZED = {401: {"description": "not signed in, or the token is wrong or expired"}}
ADMIN_ONLY = {**UNAUTHORIZED, 403: {"description": "the signed-in clinician is not an admin"}}


def _tried(username: str) -> str:
    """Who a failed sign-in claimed to be, as the audit log names them."""
    return username if service.USERNAME.fullmatch(username) else "(not a username)"


def _audit_account(
    db: DbSession,
    request: Request,
    actor: Clinician,
    action: str,
    clinician: Clinician,
    detail: dict[str, Any] | None = None,
) -> None:
    """Audit a change that ``actor`` made to ``clinician``'s account."""
    record(
        db,
        actor=actor.username,
        action=action,
        target=f"clinician:{clinician.id}",
        client=client_of(request),
        detail=detail,
    )


def _refused(
    request: Request,
    *,
    username: str,
    outcome: str,
    count: bool,
    action: str = "sign_in",
    target: str | None = None,
    **detail: Any,
) -> None:
    """Keep a refused sign-in (or password check) in the audit log, and the throttle, though
    the request fails: the caller rolls its own transaction back first (on SQLite it holds
    the write lock this one needs)."""
    client = client_of(request) or "-"
    with request.app.state.sessionmaker() as db, db.begin():
        if count:
            throttle.failed(db, username=username, client=client, now=utcnow())
        record(
            db,
            actor=_tried(username),
            action=action,
            target=target,
            outcome=outcome,
            client=client,
            detail=detail,
        )


@router.post(
    "/auth/token",
    summary="Sign in",
    description=(
        "Exchanges a username and password (an OAuth2 password form) for a bearer token. "
        "The token is also set as an HttpOnly, SameSite=strict cookie, so a browser can use "
        "the cookie instead of the `Authorization` header. Wrong credentials are a 401. "
        "An account with an authenticator also needs the form field `totp`: without it the "
        '401 says `"second_factor": "totp"`. After 5 failed sign-ins (a wrong code '
        "counts) to one account, or 20 from one client, in 15 minutes, sign-in is locked "
        "(429) until the time the message and `Retry-After` give; every server process "
        "counts the same failures."
    ),
    responses={
        401: {"description": "wrong username, password or code; or the code is needed"},
        429: {"description": "too many failed sign-ins: locked until the time given"},
    },
    dependencies=[Anyone],
)
def sign_in(
    form: Annotated[OAuth2PasswordRequestForm, Depends()],
    request: Request,
    response: Response,
    db: DbSession,
    settings: SettingsDep,
    totp: Annotated[
        str | None, Form(max_length=16, description="the authenticator's 6-digit code")
    ] = None,
) -> TokenRead:
    who = {"username": form.username, "client": client_of(request) or "-"}
    try:
        throttle.check(db, **who, now=utcnow())
    except throttle.TooManySignIns:
        db.rollback()
        _refused(request, username=form.username, outcome=REFUSED, count=False, reason="locked")
        raise
    try:
        token, access, clinician = service.sign_in(
            db,
            username=form.username,
            password=form.password,
            code=totp,
            now=utcnow(),
            hours=settings.token_hours,
            hash_cost=settings.password_hash_cost,
        )
    except service.CodeNeeded as exc:
        # Not a failure: the form asks for the code and sends the sign-in again.
        return JSONResponse(
            {"detail": exc.message, "second_factor": "totp"},
            status_code=401,
            headers={"WWW-Authenticate": "Bearer"},
        )
    except (service.WrongSignIn, service.WrongCode) as exc:
        db.rollback()
        _refused(request, username=form.username, outcome=FAILED, count=True, reason=exc.reason)
        raise
    throttle.succeeded(db, username=form.username)
    record(
        db,
        actor=clinician.username,
        action="sign_in",
        target=f"clinician:{clinician.id}",
        client=who["client"],
        detail={"second_factor": clinician.totp},
    )
    response.set_cookie(
        TOKEN_COOKIE,
        token,
        max_age=int((access.expires_at - access.created_at).total_seconds()),
        httponly=True,
        samesite="strict",
        secure=settings.cookie_secure,
    )
    warning = lost_sign_in_warning(request, settings)
    return TokenRead(access_token=token, expires_at=access.expires_at, connection_warning=warning)


@router.post(
    "/auth/logout",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Sign out",
    description=(
        "Revokes the token this request signed in with (header or cookie) and clears the "
        "sign-in cookie; the token no longer works anywhere."
    ),
    responses=UNAUTHORIZED,
)
def sign_out(
    clinician: SignedIn,
    token: SignInToken,
    request: Request,
    response: Response,
    db: DbSession,
    settings: SettingsDep,
) -> None:
    service.sign_out(db, token=token)
    record(db, actor=clinician.username, action="sign_out", client=client_of(request))
    response.delete_cookie(
        TOKEN_COOKIE, httponly=True, samesite="strict", secure=settings.cookie_secure
    )


@router.get(
    "/auth/me",
    summary="Who is signed in",
    description="The signed-in clinician's id, username, role and whether they use TOTP.",
    responses=UNAUTHORIZED,
)
def me(clinician: SignedIn) -> MeRead:
    return MeRead.model_validate(clinician)


@router.post(
    "/auth/password",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Change your password",
    description=(
        "The current password and a new one (at least 8 characters). Every other sign-in "
        "of the account ends; this one goes on. A wrong current password is a 403 and "
        "counts as a failed sign-in."
    ),
    responses={**UNAUTHORIZED, 403: {"description": "the current password is wrong"}},
)
def change_password(
    body: PasswordChange,
    clinician: SignedIn,
    token: SignInToken,
    request: Request,
    db: DbSession,
    settings: SettingsDep,
) -> None:
    client = client_of(request) or "-"
    throttle.check(db, username=clinician.username, client=client, now=utcnow())
    try:
        service.change_password(
            db,
            clinician=clinician,
            current=body.current_password,
            new=body.new_password,
            token=token,
            hash_cost=settings.password_hash_cost,
        )
    except service.WrongPassword:
        # Read before the rollback, which expires the object (reading it again would open a
        # transaction that, on SQLite, holds the write lock the one below needs).
        username, target = clinician.username, f"clinician:{clinician.id}"
        db.rollback()
        _refused(
            request,
            username=username,
            outcome=FAILED,
            count=True,
            action="password.change",
            target=target,
            reason="wrong current password",
        )
        raise
    record(
        db,
        actor=clinician.username,
        action="password.change",
        target=f"clinician:{clinician.id}",
        client=client,
    )


@router.post(
    "/auth/totp",
    summary="Start enrolling an authenticator app (TOTP)",
    description=(
        "A new secret and its otpauth:// URI for the app (30 s, 6 digits, SHA-1: what every "
        "authenticator app reads). It counts once POST /api/auth/totp/confirm gets a right "
        "code; until then sign-in is unchanged. 409 if one is on already."
    ),
    responses={**UNAUTHORIZED, 409: {"description": "an authenticator is on already"}},
)
def start_totp(clinician: SignedIn) -> TotpEnrolment:
    secret, uri = service.start_totp(clinician)
    return TotpEnrolment(secret=secret, otpauth_uri=uri)


@router.post(
    "/auth/totp/confirm",
    summary="Turn the authenticator on with its first code",
    description="From now on, signing in to this account also asks for the app's code.",
    responses={
        **UNAUTHORIZED,
        409: {"description": "no enrolment was started"},
        422: {"description": "the code does not match"},
    },
)
def confirm_totp(body: TotpCode, clinician: SignedIn, request: Request, db: DbSession) -> MeRead:
    service.confirm_totp(clinician, body.code, now=utcnow())
    _audit_account(db, request, clinician, "totp.enrol", clinician)
    return MeRead.model_validate(clinician)


@router.post(
    "/auth/totp/disable",
    summary="Turn the authenticator off",
    description="Takes the password and a current code. (Lost the phone? An admin can "
    "remove it: DELETE /api/clinicians/{id}/totp.)",
    responses={
        **UNAUTHORIZED,
        403: {"description": "the password or the code is wrong"},
        409: {"description": "no authenticator is on"},
    },
)
def disable_totp(
    body: TotpDisable,
    clinician: SignedIn,
    request: Request,
    db: DbSession,
    settings: SettingsDep,
) -> MeRead:
    service.disable_totp(
        clinician,
        password=body.password,
        code=body.code,
        now=utcnow(),
        hash_cost=settings.password_hash_cost,
    )
    _audit_account(db, request, clinician, "totp.disable", clinician)
    return MeRead.model_validate(clinician)


@router.post(
    "/clinicians",
    status_code=status.HTTP_201_CREATED,
    summary="Create a clinician's account",
    description=(
        "Admins only. Creates an account that can sign in with the given username and "
        "password, with a role: `clinician` (the default), `admin` or `researcher` (reads "
        "only the pseudonymous study data); any other role is a 422. The password is "
        "stored as an argon2 hash and never returned. A username that is taken is a 409."
    ),
    responses={**ADMIN_ONLY, 409: {"description": "the username is taken"}},
)
def create_clinician(
    body: ClinicianCreate,
    admin: AccountCreator,
    request: Request,
    db: DbSession,
    settings: SettingsDep,
) -> ClinicianRead:
    clinician = service.create_clinician(
        db,
        username=body.username,
        password=body.password,
        role=body.role,
        hash_cost=settings.password_hash_cost,
    )
    _audit_account(
        db,
        request,
        admin,
        "clinician.create",
        clinician,
        detail={"username": clinician.username, "role": clinician.role},
    )
    return ClinicianRead.model_validate(clinician)


@router.get(
    "/clinicians",
    summary="List the clinicians' accounts",
    description="Admins only. Every account, oldest first, without passwords.",
    responses=ADMIN_ONLY,
)
def list_clinicians(_admin: AccountLister, db: DbSession) -> list[ClinicianRead]:
    return [ClinicianRead.model_validate(c) for c in service.list_clinicians(db)]


@router.post(
    "/clinicians/{clinician_id}/password",
    status_code=status.HTTP_204_NO_CONTENT,
    summary="Reset a clinician's password",
    description="Admins only. Sets a new password (at least 8 characters); every sign-in "
    "of that account ends.",
    responses={**ADMIN_ONLY, 404: {"description": "no such clinician"}},
)
def reset_password(
    clinician_id: ClinicianId,
    body: PasswordReset,
    admin: Annotated[Clinician, Depends(admin_only("reset passwords"))],
    request: Request,
    db: DbSession,
    settings: SettingsDep,
) -> None:
    clinician = service.get_clinician(db, clinician_id)
    service.reset_password(
        db, clinician=clinician, new=body.password, hash_cost=settings.password_hash_cost
    )
    _audit_account(db, request, admin, "password.reset", clinician)


@router.delete(
    "/clinicians/{clinician_id}/totp",
    summary="Remove a clinician's authenticator (a lost phone)",
    description="Admins only. The account signs in with its password alone until it "
    "enrols an authenticator again.",
    responses={**ADMIN_ONLY, 404: {"description": "no such clinician"}},
)
def remove_totp(
    clinician_id: ClinicianId,
    admin: Annotated[Clinician, Depends(admin_only("remove authenticators"))],
    request: Request,
    db: DbSession,
) -> ClinicianRead:
    clinician = service.get_clinician(db, clinician_id)
    service.remove_totp(clinician)
    _audit_account(db, request, admin, "totp.remove", clinician)
    return ClinicianRead.model_validate(clinician)

"""Signing in and out, and the clinicians' accounts."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response, status
from fastapi.security import OAuth2PasswordRequestForm

from app.accounts import service
from app.accounts.auth import AccountCreator, AccountLister, Anyone, SignedIn
from app.accounts.schemas import ClinicianCreate, ClinicianRead, MeRead, TokenRead
from app.accounts.throttle import SignInThrottle
from app.api.deps import (
    TOKEN_COOKIE,
    DbSession,
    SettingsDep,
    SignInToken,
    UnitOfWorkRoute,
)
from app.db import utcnow
from app.errors import Unauthorized
from app.security.plain_http import lost_sign_in_warning

router = APIRouter(tags=["accounts"], route_class=UnitOfWorkRoute)

UNAUTHORIZED = {401: {"description": "not signed in, or the token is wrong or expired"}}
ADMIN_ONLY = {**UNAUTHORIZED, 403: {"description": "the signed-in clinician is not an admin"}}


def sign_in_throttle(request: Request) -> SignInThrottle:
    """The server's one throttle, made with the app (app.security.install_defences)."""
    return request.app.state.sign_in_throttle


@router.post(
    "/auth/token",
    summary="Sign in",
    description=(
        "Exchanges a username and password (an OAuth2 password form) for a bearer token. "
        "The token is also set as an HttpOnly, SameSite=strict cookie, so a browser can use "
        "the cookie instead of the `Authorization` header. Wrong credentials are a 401. "
        "After 5 failed sign-ins to one account, or 20 from one client, in 15 minutes, "
        "sign-in is locked (429) until the time the message and `Retry-After` give."
    ),
    responses={
        401: {"description": "wrong username or password"},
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
) -> TokenRead:
    throttle = sign_in_throttle(request)
    who = {"username": form.username, "client": request.client.host if request.client else "-"}
    throttle.check(**who)
    try:
        token, access = service.sign_in(
            db,
            username=form.username,
            password=form.password,
            now=utcnow(),
            hours=settings.token_hours,
        )
    except Unauthorized:
        throttle.failed(**who)
        raise
    throttle.succeeded(username=form.username)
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
    _account: SignedIn,
    token: SignInToken,
    response: Response,
    db: DbSession,
    settings: SettingsDep,
) -> None:
    service.sign_out(db, token=token)
    response.delete_cookie(
        TOKEN_COOKIE, httponly=True, samesite="strict", secure=settings.cookie_secure
    )


@router.get(
    "/auth/me",
    summary="Who is signed in",
    description="The signed-in clinician's id, username and role.",
    responses=UNAUTHORIZED,
)
def me(clinician: SignedIn) -> MeRead:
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
def create_clinician(body: ClinicianCreate, _admin: AccountCreator, db: DbSession) -> ClinicianRead:
    clinician = service.create_clinician(
        db, username=body.username, password=body.password, role=body.role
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

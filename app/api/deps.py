"""What every request gets: its own transaction, the settings, the signed-in clinician."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import OAuth2PasswordBearer

from app.accounts import service as accounts
from app.accounts.models import Clinician
from app.api.unit_of_work import DbSession as DbSession
from app.api.unit_of_work import UnitOfWorkRoute as UnitOfWorkRoute
from app.api.unit_of_work import get_db as get_db
from app.db import utcnow
from app.errors import Unauthorized
from app.settings import Settings

TOKEN_COOKIE = "attune_token"


async def get_settings(request: Request) -> Settings:  # async: no thread for a lookup
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_settings)]

bearer = OAuth2PasswordBearer(tokenUrl="/api/auth/token", auto_error=False)


def sign_in_token(request: Request, token: Annotated[str | None, Depends(bearer)]) -> str:
    """The request's sign-in token: the bearer header, else the cookie a browser sends."""
    token = token or request.cookies.get(TOKEN_COOKIE)
    if not token:
        raise Unauthorized("sign in first: send a bearer token or the sign-in cookie")
    return token


SignInToken = Annotated[str, Depends(sign_in_token)]


def current_clinician(db: DbSession, token: SignInToken) -> Clinician:
    return accounts.clinician_for_token(db, token=token, now=utcnow())


CurrentClinician = Annotated[Clinician, Depends(current_clinician)]

"""The one handler that turns every error into an HTTP status and a message."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DataError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout

from app.api.field_errors import field_of, message_of
from app.db import DatabaseBusy
from app.errors import DomainError

RETRY_AFTER_SECONDS = 1
log = logging.getLogger("attune")


def install_error_handlers(app: FastAPI) -> None:
    """One place maps errors to a status and a message that says what was wrong."""

    async def domain(_request: Request, exc: DomainError) -> JSONResponse:
        headers = {"WWW-Authenticate": "Bearer"} if exc.status == 401 else None
        if exc.retry_after:  # a lock-out says when to try again
            headers = {"Retry-After": str(exc.retry_after)}
        return JSONResponse({"detail": str(exc)}, status_code=exc.status, headers=headers)

    async def validation(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [
            {"field": "body", "message": "the body is not valid JSON"}
            if e["type"] == "json_invalid"
            else {"field": field_of(tuple(e["loc"])), "message": message_of(e)}
            for e in exc.errors()
        ]
        # The messages are a clinician's words; the summary names the fields for scripts too.
        summary = "; ".join(f"{e['field']}: {e['message']}" for e in errors)
        return JSONResponse({"detail": summary, "errors": errors}, status_code=422)

    async def unavailable(_request: Request, exc: Exception) -> JSONResponse:
        # Nothing was stored (the transaction rolled back): the client may send it again.
        if isinstance(exc, DatabaseBusy):
            detail = str(exc)
        elif isinstance(exc, PoolTimeout):
            detail = "the server is busy: no database connection freed in time"
        else:
            reason = str(getattr(exc, "orig", exc)).strip().splitlines()[0][:200]
            detail = f"the database cannot answer now ({reason})"
        return JSONResponse(
            {"detail": f"{detail}; nothing was stored, try again shortly"},
            status_code=503,
            headers={"Retry-After": str(RETRY_AFTER_SECONDS)},
        )

    for cls in (DatabaseBusy, OperationalError, PoolTimeout):
        app.add_exception_handler(cls, unavailable)

    async def unstorable(_request: Request, exc: Exception) -> JSONResponse:
        # The last line of defence (issue 9): a value the schemas let through but the database
        # cannot hold (a NUL byte on PostgreSQL, a number past its range) is the client's.
        log.warning("refused a value the database cannot store: %s", exc)
        message = "a value in the request cannot be stored (a NUL byte, or a number out of range)"
        return JSONResponse({"detail": message}, status_code=422)

    app.add_exception_handler(DomainError, domain)
    app.add_exception_handler(DataError, unstorable)
    app.add_exception_handler(OverflowError, unstorable)
    app.add_exception_handler(RequestValidationError, validation)

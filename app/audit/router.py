"""The audit log for admins: read it page by page, and check its chain."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from app.accounts.router import ADMIN_ONLY
from app.api.deps import DbSession, UnitOfWorkRoute
from app.api.ids import MAX_ID
from app.audit import service
from app.audit.auth import AuditReader
from app.audit.schemas import AuditEntryRead, AuditPage, AuditVerdict

router = APIRouter(
    tags=["audit"],
    route_class=UnitOfWorkRoute,
    dependencies=[AuditReader],
    responses=ADMIN_ONLY,
)


@router.get(
    "/audit",
    summary="The audit log, newest first",
    description="Admins only. Sign-ins (failed too), sign-outs, reads of patient data, "
    "exports, imports, overrides, new sessions' settings and account changes; `cursor` "
    "(the answer's next_cursor) pages back to older entries.",
)
def list_audit(
    db: DbSession,
    limit: Annotated[int, Query(ge=1, le=500, description="at most this many entries")] = 100,
    cursor: Annotated[
        int | None, Query(ge=1, le=MAX_ID, description="entries with seq below this")
    ] = None,
) -> AuditPage:
    found = service.entries(db, limit=limit, before=cursor)
    more = len(found) == limit and found[-1].seq > 1
    return AuditPage(
        items=[AuditEntryRead.model_validate(e) for e in found],
        next_cursor=found[-1].seq if more else None,
    )


@router.get(
    "/audit/verify",
    summary="Whether the audit chain is intact",
    description="Admins only. Walks every entry from the first, recomputing each hash: the "
    "first entry missing, altered or out of place is named.",
)
def verify_audit(db: DbSession) -> AuditVerdict:
    verdict = service.verify(db)
    return AuditVerdict(
        entries=verdict.entries,
        intact=verdict.intact,
        broken_at=verdict.broken_at,
        reason=verdict.reason,
        head=verdict.head,
    )

"""Report endpoints: a session in every registered format, a study as CSVs, the record."""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator
from typing import Annotated
from zoneinfo import ZoneInfo

from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import StreamingResponse
from sqlalchemy.orm import Session

from app.accounts.models import Clinician
from app.api.deps import DbSession, SettingsDep, UnitOfWorkRoute
from app.api.ids import MAX_ID, id_in_path
from app.audit.service import record
from app.audit.web import client_of
from app.db import utcnow
from app.errors import Invalid
from app.reports import service, study
from app.reports.auth import (
    ExportRecordReader,
    FormatReader,
    ReportReader,
    StudyExporter,
    StudyPseudonyms,
)
from app.reports.formats import FORMATS, format_help
from app.reports.schemas import ExportRecordRead, ReportFormat, ReportFormatList
from app.settings import Settings

SessionId = id_in_path("session")
router = APIRouter(tags=["reports"], route_class=UnitOfWorkRoute)

FORMAT_HELP = format_help()


def clinic_zone(settings: Settings) -> ZoneInfo:
    """The clinic's time zone (setting timezone, an IANA name; UTC until it is set)."""
    return ZoneInfo(settings.timezone)


@contextlib.contextmanager
def _writer(request: Request) -> Iterator[Session]:
    """A write transaction of its own: report requests read through the read-only engine."""
    factory = request.app.state.sessionmaker
    with factory() as db, db.begin():
        yield db


# The HTML report loads nothing: only its own inline style and data: images.
HTML_POLICY = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"


def _headers(filename: str, *, inline: bool) -> dict[str, str]:
    return {
        "Content-Disposition": f'{"inline" if inline else "attachment"}; filename="{filename}"',
        "Cache-Control": "no-store",  # a patient's data: not kept in shared caches
        "X-Content-Type-Options": "nosniff",
    }


def _send(export: service.Export) -> Response:
    headers = _headers(export.filename, inline=export.inline)
    if export.media_type.startswith("text/html"):
        headers["Content-Security-Policy"] = HTML_POLICY
    return Response(content=export.body, media_type=export.media_type, headers=headers)


def _record(
    request: Request, clinician: Clinician, kind: str, format: str, export, target: str
) -> None:
    # Committed before the file is sent: no export leaves without its record.
    with _writer(request) as db:
        exported = service.record_export(
            db,
            kind=kind,
            format=format,
            export=export,
            clinician=clinician,
            via="api",
            now=utcnow(),
        )
        record(
            db,
            actor=clinician.username,
            action=kind.replace(" ", "."),
            target=target,
            client=client_of(request),
            detail={"format": format, "export": exported.id},
        )


@router.get(
    "/report-formats",
    response_model=ReportFormatList,
    summary="Every format a session's report comes in",
    description="From the one registry of formats (app/reports/formats.py): each format's "
    "name for GET /api/sessions/{id}/report?format=, its label, media type, file extension "
    "and whether the browser shows it inline.",
)
def report_formats(_account: FormatReader) -> dict:
    return {
        "items": [
            {
                "name": f.name,
                "label": f.label,
                "media_type": f.media_type,
                "extension": f.extension,
                "inline": f.inline,
            }
            for f in FORMATS.values()
        ]
    }


@router.get(
    "/sessions/{session_id}/report",
    summary="A session's report or export in one format",
    description="Formats: " + FORMAT_HELP + ". The file name holds the patient's code, the "
    "session id and its date, never a name. Every export is recorded (GET /api/exports).",
    response_class=Response,
    responses={
        200: {
            "content": {f.media_type: {} for f in FORMATS.values()},
            "description": "the file, with a Content-Disposition file name",
        }
    },
)
def session_report(
    request: Request,
    session_id: SessionId,
    clinician: ReportReader,
    db: DbSession,
    settings: SettingsDep,
    format: Annotated[ReportFormat, Query(description=FORMAT_HELP)] = "pdf",
) -> Response:
    export = service.session_report(
        db,
        clinician=clinician,
        session_id=session_id,
        format=format,
        now=utcnow(),
        zone=clinic_zone(settings),
        site=settings.site_name,
    )
    _record(request, clinician, "session report", format, export, f"session:{session_id}")
    return _send(export)


def _ids(text: str | None) -> list[int] | None:
    if text is None or not text.strip():
        return None
    try:
        ids = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise Invalid(
            f"patient_ids must be patient ids separated by commas, e.g. 1,2,3; not {text!r}"
        ) from None
    if any(not 1 <= i <= MAX_ID for i in ids):
        raise Invalid(f"patient ids are whole numbers from 1 to {MAX_ID}")
    return ids


@router.get(
    "/studies/export",
    summary="Every session of some patients as tidy CSVs with their data dictionary (zip)",
    description="sessions.csv, windows.csv and events.csv hold a session_id and a "
    "patient_code column; data_dictionary.csv explains every column and unit. Notes and "
    "other free text a clinician typed are left out. A clinician exports their own patients; "
    "an admin anyone's. A researcher exports anyone's finished or aborted sessions, each "
    "patient_code replaced by the participant's pseudonym, and chooses them with "
    "`participants` (patient_ids is a 403 for a researcher).",
    response_class=Response,
    responses={200: {"content": {"application/zip": {}}, "description": "the zip"}},
)
def study_export(
    request: Request,
    clinician: StudyExporter,
    pseudonyms: StudyPseudonyms,
    db: DbSession,
    patient_ids: Annotated[
        str | None,
        Query(description="patient ids separated by commas; default every patient you see"),
    ] = None,
    participants: Annotated[
        str | None,
        Query(
            max_length=20_000,
            description="participants' pseudonyms (GET /api/studies/participants) separated "
            "by commas, instead of patient_ids",
        ),
    ] = None,
) -> Response:
    ids = _ids(patient_ids)
    if participants is not None and participants.strip():
        names = [part.strip() for part in participants.split(",") if part.strip()]
        chosen = study.patient_ids_of(db, reader=clinician, pseudonyms=pseudonyms, names=names)
        ids = [*(ids or []), *chosen]
    export = service.study_export(
        db, clinician=clinician, patient_ids=ids, now=utcnow(), pseudonyms=pseudonyms
    )
    _record(request, clinician, "study export", "csv", export, "study")
    # Streamed: thousands of sessions pass through one at a time, read on their own.
    state = request.app.state
    return StreamingResponse(
        export.chunks(functools.partial(state.sessionmaker, bind=state.reader)),
        media_type=export.media_type,
        headers=_headers(export.filename, inline=False),
    )


@router.get(
    "/exports",
    response_model=list[ExportRecordRead],
    summary="The record of exports and imports, newest first",
    description="An admin sees every record; a clinician their own.",
)
def list_exports(clinician: ExportRecordReader, db: DbSession) -> list:
    return service.list_exports(db, clinician=clinician)

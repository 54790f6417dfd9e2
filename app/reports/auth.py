"""Who may use the reports routes: reports are clinical; study data is every role's."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from app.accounts.auth import ClinicianOnly, SignedIn
from app.accounts.models import Clinician
from app.api.deps import CurrentClinician, DbSession
from app.api.ids import id_in_path
from app.errors import Forbidden
from app.reports import pseudonyms, study
from app.reports.pseudonyms import Pseudonyms
from app.sessions.models import TherapySession

SessionId = id_in_path("session")
STUDY_ROLES = frozenset({"admin", "clinician", "researcher"})

# The formats a report comes in: reference data, no patient's.
FormatReader = SignedIn
# A session's report names its patient: their clinician or an admin (404 for another's).
ReportReader = ClinicianOnly
# Who exported what: an admin all of it, a clinician their own; not a researcher.
ExportRecordReader = ClinicianOnly


def study_reader(account: CurrentClinician) -> Clinician:
    """A clinician (their own patients'), an admin or a researcher (everyone's, pseudonymous)."""
    if account.role not in STUDY_ROLES:
        raise Forbidden(f"a {account.role} cannot read study data")
    return account


StudyReader = Annotated[Clinician, Depends(study_reader)]


def study_pseudonyms(request: Request) -> Pseudonyms:
    return pseudonyms.for_app(request.app.state)


StudyPseudonyms = Annotated[Pseudonyms, Depends(study_pseudonyms)]


def studied_session(session_id: SessionId, reader: StudyReader, db: DbSession) -> TherapySession:
    """A finished session the reader may study: a 404 otherwise, as for one that is missing."""
    return study.studied_session(db, reader=reader, session_id=session_id)


StudiedSession = Annotated[TherapySession, Depends(studied_session)]


def study_exporter(reader: StudyReader, request: Request) -> Clinician:
    """A study reader; a researcher chooses participants by pseudonym, never by patient id."""
    if reader.is_researcher and "patient_ids" in request.query_params:
        raise Forbidden(
            "a researcher chooses participants by pseudonym (participants=R-...), not by "
            "the clinic's patient ids"
        )
    return reader


StudyExporter = Annotated[Clinician, Depends(study_exporter)]

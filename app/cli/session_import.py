"""``attune session import``: a session recreated from its JSON export, all or nothing."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from app.arguments import CommandError, command_group
from app.cli.database import migrated_db
from app.cli.exports import record_from_cli

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

    from app.accounts.models import Clinician


def _import_clinician(db: Session, username: str | None) -> Clinician:
    """The clinician named, or the only admin when none is."""
    from sqlalchemy import select

    from app.accounts.models import Clinician

    if username is not None:
        clinician = db.scalar(select(Clinician).where(Clinician.username == username))
        if clinician is None:
            raise CommandError(f"there is no clinician {username!r} on this server")
        return clinician
    admins = list(db.scalars(select(Clinician).where(Clinician.role == "admin")))
    if len(admins) != 1:
        found = "no admin" if not admins else f"{len(admins)} admins"
        raise CommandError(
            f"this server has {found}; name the clinician the session is for with "
            "--clinician USERNAME"
        )
    return admins[0]


def cmd_session_import(args: argparse.Namespace) -> int:
    from app.db import utcnow
    from app.reports.importer import import_session, read_document

    try:
        raw = Path(args.file).read_bytes()
    except OSError as exc:
        raise CommandError(f"cannot read {args.file}: {exc.strerror}") from None
    with migrated_db() as db:
        document = read_document(raw)
        clinician = _import_clinician(db, args.clinician)
        now = utcnow()
        imported = import_session(db, document=document, clinician=clinician, now=now)
        record_from_cli(
            db,
            kind="session import",
            format="json",
            clinician=clinician,
            now=now,
            session_ids=(imported.session.id,),
            patient_ids=(imported.patient.id,),
            details={
                "source_session_id": imported.source_session_id,
                "exported_at": document.get("exported_at"),
                "attune_version": document.get("attune_version"),
            },
        )
    session = imported.session
    print(
        f"imported session {imported.source_session_id} as session {session.id} "
        f"({session.status}, {imported.entries} log entries, replay consistent) for "
        f"{'new' if imported.new_patient else 'existing'} patient {imported.patient.code}, "
        f"clinician {clinician.username}"
    )
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune session import FILE [--clinician USERNAME]``."""
    sessions = command_group(commands, "session", "sessions")
    imports = sessions.add_parser(
        "import",
        help="recreate a session from its JSON export (all or nothing)",
        description="Reads a session export (GET /api/sessions/{id}/report?format=json), "
        "checks that its log replays to the state it includes, and stores it under new ids: "
        "the patient (found by code, or made), the intake, the session and its log. Its new "
        "device tokens are not shown: an imported session takes no device.",
    )
    imports.add_argument("file", metavar="FILE", help="the session's JSON export")
    imports.add_argument(
        "--clinician",
        metavar="USERNAME",
        help="the clinician it is for (default: the server's only admin)",
    )
    imports.set_defaults(run=cmd_session_import)

"""``attune export study``: the study export, written to a folder and recorded."""

from __future__ import annotations

import argparse
import contextlib
import getpass
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.arguments import CommandError, command_group, output_folder, positive_int
from app.cli.database import migrated_db

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

EXIT_NOTHING = 1  # ran as asked and found no sessions: no file written (2 is a usage error)


def _system_user() -> str | None:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no name for this account (e.g. a container's bare uid)
        return None


def record_from_cli(db: Session, **record: Any) -> None:
    """Record an export (or import) made on this computer, with who ran the command."""
    from app.audit.service import record as audit
    from app.reports.service import record_export

    user = _system_user()
    exported = record_export(db, via="cli", system_user=user, **record)
    sessions = exported.session_ids
    audit(
        db,
        actor="cli",
        action=exported.kind.replace(" ", "."),
        target="study" if exported.kind == "study export" else f"session:{sessions[0]}",
        detail={"format": exported.format, "export": exported.id, "system_user": user},
    )


def _patient_ids(values: list[str] | None) -> list[int] | None:
    if not values:
        return None
    ids = []
    for value in values:
        for part in value.split(","):
            if part.strip():
                ids.append(positive_int(part.strip()))
    return ids


def cmd_export_study(args: argparse.Namespace) -> int:
    from app.db import utcnow
    from app.reports.service import study_export

    try:
        patient_ids = _patient_ids(args.patient_ids)
    except argparse.ArgumentTypeError as exc:
        raise CommandError(f"--patient-ids: {exc}") from None
    out = Path(args.out)
    path = None
    try:
        with migrated_db() as db:
            now = utcnow()
            export = study_export(db, clinician=None, patient_ids=patient_ids, now=now)
            if not export.session_ids:
                # An empty zip would pass for data; nothing was exported, so nothing recorded.
                whose = (
                    f"patient(s) {', '.join(map(str, export.patient_ids))} have"
                    if patient_ids
                    else "the database holds"
                )
                print(f"attune: nothing to export: {whose} no sessions", file=sys.stderr)
                return EXIT_NOTHING
            record_from_cli(
                db, kind="study export", format="csv", export=export, clinician=None, now=now
            )
            try:
                out.mkdir(parents=True, exist_ok=True)
                path = out / export.filename
                with path.open("wb") as file:
                    for chunk in export.chunks(lambda: contextlib.nullcontext(db)):
                        file.write(chunk)
            except OSError as exc:
                raise CommandError(f"cannot write to {out}: {exc.strerror}") from None
    except BaseException:
        # Not recorded, so not exported: the file goes too.
        if path is not None:
            path.unlink(missing_ok=True)
        raise
    print(f"wrote {path}: {len(export.session_ids)} sessions of {len(export.patient_ids)} patients")
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune export study --out DIR [--patient-ids ID ...]``."""
    exports = command_group(commands, "export", "exports", "WHAT")
    study = exports.add_parser(
        "study",
        help="every session of some patients as tidy CSVs with a data dictionary (one zip)",
        description="Writes DIR/attune-study-<time>.zip with sessions.csv, windows.csv, "
        "events.csv and data_dictionary.csv; notes and other free text are left out. The "
        "export is recorded. Exit codes: 0 written, 1 no sessions to export (no file "
        "written, nothing recorded), 2 bad arguments or an unknown patient id.",
    )
    study.add_argument(
        "--out", required=True, type=output_folder, metavar="DIR", help="folder to write the zip to"
    )
    study.add_argument(
        "--patient-ids",
        nargs="+",
        metavar="ID",
        help="patient ids (space or comma separated); default every patient",
    )
    study.set_defaults(run=cmd_export_study)

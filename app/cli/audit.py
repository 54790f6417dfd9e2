"""``attune audit verify`` and ``attune audit list``: the audit log, read on the server."""

from __future__ import annotations

import argparse
import json
from datetime import UTC, datetime

from app.arguments import command_group, positive_int
from app.cli.database import migrated_db


def cmd_audit_verify(args: argparse.Namespace) -> int:
    from app.audit import service

    with migrated_db() as db:
        verdict = service.verify(db)
    if verdict.intact:
        print(f"{verdict.entries} entries, chain intact (head {verdict.head})")
        return 0
    print(
        f"chain broken at entry {verdict.broken_at}: {verdict.reason} "
        f"({verdict.entries} entries before it hold)"
    )
    return 1


def _since(text: str) -> datetime:
    try:
        when = datetime.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a date or time; give ISO 8601, e.g. 2026-12-01 or "
            "2026-12-01T08:00+01:00"
        ) from None
    return when if when.tzinfo else when.replace(tzinfo=UTC)


def cmd_audit_list(args: argparse.Namespace) -> int:
    from app.audit import service

    with migrated_db() as db:
        found = service.entries(db, limit=args.limit, since=args.since, actor=args.actor)
    for entry in reversed(found):  # oldest first, as a log reads
        detail = json.dumps(entry.detail, sort_keys=True) if entry.detail else ""
        print(
            f"{entry.seq:>6}  {entry.at.isoformat(timespec='seconds')}  {entry.actor}  "
            f"{entry.action}  {entry.target or '-'}  {entry.outcome}  {entry.client or '-'}  "
            f"{detail}".rstrip()
        )
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune audit verify``, ``attune audit list [--since WHEN] [--actor NAME]``."""
    audit = command_group(commands, "audit", "the tamper-evident audit log")
    verify = audit.add_parser(
        "verify",
        help="walk the hash chain: exit 0 if intact, 1 naming the first broken entry",
    )
    verify.set_defaults(run=cmd_audit_verify)
    listing = audit.add_parser("list", help="entries, oldest first (the newest --limit)")
    listing.add_argument("--since", type=_since, help="from this time on (ISO 8601; UTC if bare)")
    listing.add_argument("--actor", help="only this actor (a username, or cli)")
    listing.add_argument(
        "--limit", type=positive_int, default=1000, help="at most this many (1000)"
    )
    listing.set_defaults(run=cmd_audit_list)

"""``attune start``, ``attune healthcheck`` and ``attune db``: running a clinic's server."""

from __future__ import annotations

import argparse
import ssl
import sys
import urllib.error
import urllib.request
from pathlib import Path

from app.arguments import CommandError, command_group, output_file, port
from app.operations.serving import (
    add_listen_options,
    serve,
    server_options,
    serving_settings,
    worker_count,
)
from app.operations.startup import StartError, load_settings, prepare


def cmd_start(args: argparse.Namespace) -> int:
    settings = serving_settings(args)
    options = server_options(settings)
    workers = worker_count(args, settings)
    for line in prepare(settings):
        print(line, flush=True)
    serve(args, options, workers)
    return 0


def cmd_healthcheck(args: argparse.Namespace) -> int:
    context = None
    scheme = "http"
    try:
        direct = load_settings().tls == "direct"
    except StartError as exc:
        print(f"attune: unhealthy: {exc}", file=sys.stderr)
        return 1
    if direct:
        # Its own loopback address: the certificate names the clinic's host, not 127.0.0.1.
        scheme, context = "https", ssl._create_unverified_context()
    url = f"{scheme}://127.0.0.1:{args.port}/api/health"
    try:
        with urllib.request.urlopen(url, timeout=5, context=context) as answer:
            ok = answer.status == 200
    except (urllib.error.URLError, OSError) as exc:
        print(f"attune: unhealthy: {url}: {exc}", file=sys.stderr)
        return 1
    return 0 if ok else 1


def cmd_db_backup(args: argparse.Namespace) -> int:
    from app.operations.backup import BackupError, backup

    try:
        summary = backup(load_settings().resolved_database_url, Path(args.file))
    except BackupError as exc:
        raise CommandError(str(exc)) from None
    print(f"wrote {args.file}: {summary.describe()}")
    return 0


def cmd_db_restore(args: argparse.Namespace) -> int:
    from app.operations.backup import BackupError, restore

    try:
        summary = restore(load_settings().resolved_database_url, Path(args.file), force=args.force)
    except BackupError as exc:
        raise CommandError(str(exc)) from None
    print(f"restored {args.file}: {summary.describe()}")
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Register this module's commands on ``attune``."""
    start = commands.add_parser(
        "start",
        help="what a container runs: check the settings, migrate, create the first admin, serve",
        description="Refuses unsafe settings in production mode (ATTUNE_MODE=production), "
        "brings the database to the newest migration, creates ATTUNE_ADMIN_USERNAME with "
        "ATTUNE_ADMIN_PASSWORD(_FILE) if it does not exist, and serves (HTTPS with --certfile "
        "and --keyfile, else as ATTUNE_TLS says). Exit code 2 with a message when it cannot "
        "start.",
    )
    add_listen_options(start)
    start.set_defaults(run=cmd_start)

    health = commands.add_parser(
        "healthcheck",
        help="exit 0 if this computer's server answers /api/health (Docker's health check)",
    )
    health.add_argument("--port", type=port, default=8000, help="its port here (default 8000)")
    health.set_defaults(run=cmd_healthcheck)

    actions = command_group(
        commands, "db", "back up and restore the database (ATTUNE_DATABASE_URL)"
    )
    made = actions.add_parser(
        "backup",
        help="write a backup of the database to a new FILE, while the server runs",
        description="SQLite: a copy made with SQLite's online backup API. PostgreSQL: a "
        "logical export (gzipped JSON lines) of one consistent moment. Never overwrites FILE.",
    )
    made.add_argument(
        "file", type=output_file, metavar="FILE", help="the backup file to write (must not exist)"
    )
    made.set_defaults(run=cmd_db_backup)
    back = actions.add_parser(
        "restore",
        help="replace the database with a backup (refuses a non-empty database without --force)",
        description="Restores a backup made by attune db backup, from either database into "
        "either, all or nothing, and brings it to the newest migration. Stop the server first.",
    )
    back.add_argument("file", metavar="FILE", help="the backup file")
    back.add_argument(
        "--force", action="store_true", help="replace a database that holds data (all of it)"
    )
    back.set_defaults(run=cmd_db_restore)

"""``attune migrate`` and ``attune serve``: the clinic server on this computer."""

from __future__ import annotations

import argparse

from app.cli.database import migrated_db
from app.operations.serving import add_listen_options


def cmd_migrate(args: argparse.Namespace) -> int:
    from app.migrate import migrate
    from app.operations.startup import load_settings

    print(migrate(load_settings().resolved_database_url))
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from app.operations.serving import serve, server_options, serving_settings, worker_count

    settings = serving_settings(args)
    options = server_options(settings)
    workers = worker_count(args, settings)
    with migrated_db(settings):
        pass  # only its check: each worker opens the database itself
    serve(args, options, workers)
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune migrate`` and ``attune serve``."""
    migrate_command = commands.add_parser(
        "migrate", help="bring the database (ATTUNE_DATABASE_URL) to the newest schema"
    )
    migrate_command.set_defaults(run=cmd_migrate)

    server = commands.add_parser(
        "serve",
        help="run the clinic server",
        description="Refuses unsafe settings in production mode (ATTUNE_MODE=production) and "
        "a database that is not at the newest migration, then serves: HTTPS with --certfile "
        "and --keyfile (or ATTUNE_TLS=direct), else plain HTTP for a reverse proxy in front "
        "(docs/deploy.md). Exit code 2 with a message when it cannot start.",
    )
    add_listen_options(server)
    server.set_defaults(run=cmd_serve)

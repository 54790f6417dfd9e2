"""``attune user create``: a clinician's account, made on the server's computer."""

from __future__ import annotations

import argparse

from app.accounts.service import create_clinician
from app.arguments import command_group
from app.cli.database import migrated_db
from app.cli.password import password


def cmd_user_create(args: argparse.Namespace) -> int:
    secret = password(f"password for {args.username}: ", confirm=True)
    with migrated_db() as db:
        clinician = create_clinician(
            db,
            username=args.username,
            password=secret,
            role="admin" if args.admin else "clinician",
        )
        print(f"created {clinician.role} {clinician.username!r}")
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune user create USERNAME [--admin]``."""
    users = command_group(commands, "user", "clinicians' accounts")
    create = users.add_parser(
        "create", help="make an account (password from a prompt or ATTUNE_PASSWORD)"
    )
    create.add_argument("username")
    create.add_argument("--admin", action="store_true", help="may see every clinician's data")
    create.set_defaults(run=cmd_user_create)

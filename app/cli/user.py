"""``attune user create``: an admin's, clinician's or researcher's account, made on the server."""

from __future__ import annotations

import argparse

from app.accounts.models import ROLES
from app.accounts.service import create_clinician
from app.arguments import command_group
from app.cli.database import migrated_db
from app.cli.password import password

ROLE_HELP = (
    "clinician (the default): their own patients; admin: every patient and the accounts; "
    "researcher: the pseudonymous study data only, read-only"
)


def cmd_user_create(args: argparse.Namespace) -> int:
    secret = password(f"password for {args.username}: ", confirm=True)
    with migrated_db() as db:
        clinician = create_clinician(
            db, username=args.username, password=secret, role=args.role or "clinician"
        )
        print(f"created {clinician.role} {clinician.username!r}")
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune user create USERNAME [--role admin|clinician|researcher | --admin]``."""
    users = command_group(commands, "user", "accounts: admins, clinicians, researchers")
    create = users.add_parser(
        "create", help="make an account (password from a prompt or ATTUNE_PASSWORD)"
    )
    create.add_argument("username")
    role = create.add_mutually_exclusive_group()
    role.add_argument("--role", choices=ROLES, help=ROLE_HELP)
    role.add_argument(
        "--admin", dest="role", action="store_const", const="admin", help="the same as --role admin"
    )
    create.set_defaults(run=cmd_user_create)

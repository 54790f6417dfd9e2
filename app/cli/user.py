"""``attune user create`` and ``attune user password``: the accounts, made on the server."""

from __future__ import annotations

import argparse

from app.accounts.roles import ROLES
from app.arguments import command_group
from app.cli.database import migrated_db
from app.cli.password import password

ROLE_HELP = (
    "clinician (the default): their own patients; admin: every patient and the accounts; "
    "researcher: the pseudonymous study data only, read-only"
)


def cmd_user_create(args: argparse.Namespace) -> int:
    from app.accounts.service import create_clinician
    from app.audit.service import record
    from app.operations.startup import load_settings

    secret = password(f"password for {args.username}: ", confirm=True)
    settings = load_settings()
    with migrated_db(settings) as db:
        clinician = create_clinician(
            db,
            username=args.username,
            password=secret,
            role=args.role or "clinician",
            hash_cost=settings.password_hash_cost,
        )
        record(
            db,
            actor="cli",
            action="clinician.create",
            target=f"clinician:{clinician.id}",
            detail={"username": clinician.username, "role": clinician.role},
        )
        print(f"created {clinician.role} {clinician.username!r}")
    return 0


def cmd_user_password(args: argparse.Namespace) -> int:
    from app.accounts.service import by_username, reset_password
    from app.audit.service import record
    from app.operations.startup import load_settings

    settings = load_settings()
    with migrated_db(settings) as db:
        clinician = by_username(db, args.username)
        secret = password(f"new password for {args.username}: ", confirm=True)
        reset_password(db, clinician=clinician, new=secret, hash_cost=settings.password_hash_cost)
        record(db, actor="cli", action="password.reset", target=f"clinician:{clinician.id}")
        print(f"set a new password for {clinician.username!r}; their sign-ins have ended")
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune user create USERNAME [--role ROLE | --admin]``, ``attune user password NAME``."""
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
    reset = users.add_parser(
        "password",
        help="set a new password for an account (from a prompt or ATTUNE_PASSWORD); "
        "every sign-in of it ends",
    )
    reset.add_argument("username")
    reset.set_defaults(run=cmd_user_password)

"""``attune user create`` and ``attune user password``: accounts, on the server's computer."""

from __future__ import annotations

import argparse

from app.accounts.service import by_username, create_clinician, reset_password
from app.arguments import command_group
from app.audit.service import record
from app.cli.database import migrated_db
from app.cli.password import password
from app.operations.startup import load_settings


def cmd_user_create(args: argparse.Namespace) -> int:
    secret = password(f"password for {args.username}: ", confirm=True)
    settings = load_settings()
    with migrated_db(settings) as db:
        clinician = create_clinician(
            db,
            username=args.username,
            password=secret,
            role="admin" if args.admin else "clinician",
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
    settings = load_settings()
    with migrated_db(settings) as db:
        clinician = by_username(db, args.username)
        secret = password(f"new password for {args.username}: ", confirm=True)
        reset_password(db, clinician=clinician, new=secret, hash_cost=settings.password_hash_cost)
        record(db, actor="cli", action="password.reset", target=f"clinician:{clinician.id}")
        print(f"set a new password for {clinician.username!r}; their sign-ins have ended")
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune user create USERNAME [--admin]``, ``attune user password USERNAME``."""
    users = command_group(commands, "user", "clinicians' accounts")
    create = users.add_parser(
        "create", help="make an account (password from a prompt or ATTUNE_PASSWORD)"
    )
    create.add_argument("username")
    create.add_argument("--admin", action="store_true", help="may see every clinician's data")
    create.set_defaults(run=cmd_user_create)
    reset = users.add_parser(
        "password",
        help="set a new password for an account (from a prompt or ATTUNE_PASSWORD); "
        "every sign-in of it ends",
    )
    reset.add_argument("username")
    reset.set_defaults(run=cmd_user_password)

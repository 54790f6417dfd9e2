"""The one password prompt: ATTUNE_PASSWORD, else asked for in a terminal."""

from __future__ import annotations

import getpass
import os
import sys

from app.arguments import CommandError


def password(prompt: str, *, whose: str = "the password", confirm: bool = False) -> str:
    """ATTUNE_PASSWORD, or typed at ``prompt`` (twice with ``confirm``: a new password)."""
    given = os.environ.get("ATTUNE_PASSWORD")
    if given is not None:
        return given
    if not sys.stdin.isatty():
        raise CommandError(f"give {whose} in ATTUNE_PASSWORD, or run in a terminal")
    typed = getpass.getpass(prompt)
    if confirm and getpass.getpass("again: ") != typed:
        raise CommandError("the two passwords differ")
    return typed

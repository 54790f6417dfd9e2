"""The ``attune`` command line: each group of commands registers itself with ``add_commands``."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from app.adaptation.errors import AdaptationError
from app.approach import cli as approach
from app.arguments import CommandError
from app.cli import audit, bench, devices, exports, server, session_import, simulate, user
from app.operations import commands as operations
from app.operations.startup import StartError

# In the order `attune --help` lists them.
GROUPS = (
    approach,
    simulate,
    bench,
    server,
    devices,
    user,
    session_import,
    exports,
    audit,
    operations,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="attune", description="Socially assistive robot therapy that adapts to each patient."
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for group in GROUPS:
        group.add_commands(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = args.run(args)
        sys.stdout.flush()  # here, where a reader gone away is caught, not at exit
        return code
    except (AdaptationError, CommandError, StartError) as exc:
        print(f"attune: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (`attune … | head`): no traceback, and nothing more to write.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1

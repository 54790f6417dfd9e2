"""Types for command-line options, each refusing a bad value with a message naming it, and
the error a command refuses to run with."""

from __future__ import annotations

import argparse
import math
from pathlib import Path


class CommandError(Exception):
    """A command that cannot run as asked; printed without a traceback, exit code 2."""


def command_group(
    commands: argparse._SubParsersAction, name: str, help: str, metavar: str = "ACTION"
) -> argparse._SubParsersAction:
    """``attune NAME ACTION``: a command made of subcommands, one of which must be given."""
    group = commands.add_parser(name, help=help)
    return group.add_subparsers(dest=name, metavar=metavar, required=True)


def _whole(text: str, least: int, wording: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"{text} must be {wording}")
    return value


def positive_int(text: str) -> int:
    return _whole(text, 1, "at least 1")


def non_negative_int(text: str) -> int:
    return _whole(text, 0, "0 or more")


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number")
    return value


def positive_float(text: str) -> float:
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} must be a positive number")
    return value


def non_negative_float(text: str) -> float:
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be 0 or more")
    return value


def port(text: str) -> int:
    value = positive_int(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"{text} is not a port (1-65535)")
    return value


def port_or_zero(text: str) -> int:
    """A port, or 0 for any free one."""
    if text.strip() == "0":
        return 0
    try:
        return port(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r} is not 0 (any free port) or 1-65535") from None


def _can_hold_a_file(folder: Path) -> None:
    import tempfile  # the commands' that write, not every `attune` start's

    with tempfile.TemporaryFile(dir=folder):
        pass


def output_folder(text: str) -> str:
    """A folder a command will write into, checked before the command runs rather than after."""
    folder = Path(text)
    if folder.exists() and not folder.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _can_hold_a_file(folder)
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot write to {text}: {exc.strerror}") from None
    finally:
        # The command makes the folder when it writes; a refused or interrupted run leaves none.
        for made in missing:
            if made.is_dir():
                made.rmdir()
    return text


def output_file(text: str) -> str:
    """A file a command will write, in a folder that exists and can hold it."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder: give a file's name")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"there is no folder {path.parent}")
    try:
        _can_hold_a_file(path.parent)
    except OSError as exc:
        raise argparse.ArgumentTypeError(
            f"cannot write a file in {path.parent}: {exc.strerror}"
        ) from None
    return text


def database_url(text: str) -> str:
    """A SQLite or PostgreSQL URL whose driver is installed; a SQLite file's folder writable."""
    from sqlalchemy.engine import make_url

    from app.settings import database_url_problem

    problem = database_url_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    url = make_url(text)
    shown = text if url.password is None else url.render_as_string(hide_password=True)
    if url.get_backend_name() == "sqlite":
        if not url.database or url.database == ":memory:":
            raise argparse.ArgumentTypeError(f"give SQLite a file ({shown} is in memory)")
        output_folder(str(Path(url.database).parent))
    return text


def server_url(text: str) -> str:
    if not text.startswith(("http://", "https://")) or not text.split("://", 1)[1]:
        raise argparse.ArgumentTypeError(f"{text!r} is not an http:// or https:// URL")
    return text.rstrip("/")

"""A device's command as a process: stopped by SIGTERM, or run on its own outside ``attune``."""

from __future__ import annotations

import argparse
import signal
import threading
from collections.abc import Callable


def stop_on_sigterm(stop: threading.Event | None = None) -> threading.Event:
    """``stop``, or a new event, set when the process is asked to end (the main thread only)."""
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


def run_alone(
    prog: str,
    add_arguments: Callable[[argparse.ArgumentParser], None],
    main: Callable[[argparse.Namespace], int],
    argv: list[str] | None = None,
) -> int:
    """One device command as a program of its own, e.g. ``attune scale bridge``."""
    parser = argparse.ArgumentParser(prog=prog)
    add_arguments(parser)
    return main(parser.parse_args(argv))

"""A device's command as a process: stopped by SIGTERM, or run on its own outside ``attune``."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Callable
from typing import Protocol

EXIT_OK = 0
EXIT_USAGE = 2  # the command cannot start: its arguments, its spool or its device


def stop_on_sigterm(stop: threading.Event | None = None) -> threading.Event:
    """``stop``, or a new event, set when the process is asked to end (the main thread only)."""
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


class Bridge(Protocol):
    """What a device's bridge offers its command: run until stopped, stop, close."""

    def run(self, stop: threading.Event) -> int: ...

    def stop(self) -> None: ...

    def close(self) -> None: ...


def run_device_bridge(
    prog: str,
    open_bridge: Callable[[], Bridge],
    errors: tuple[type[Exception], ...],
    stop: threading.Event | None = None,
) -> int:
    """Open a bridge and run it until stopped; EXIT_USAGE if opening raises one of ``errors``."""
    try:
        bridge = open_bridge()
    except errors as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    stop = stop_on_sigterm(stop)
    try:
        return bridge.run(stop)
    except KeyboardInterrupt:
        bridge.stop()
        return EXIT_OK
    finally:
        bridge.close()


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

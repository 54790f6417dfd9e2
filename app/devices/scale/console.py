"""The simulated balance's console: drop, remove, tare or put weight by typing on standard input."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable

from app.devices.scale.simulator import ScaleSimulator


def console(simulator: ScaleSimulator, stop: threading.Event, say: Callable[[str], None]) -> None:
    """Obey typed commands until ``quit`` or the end of standard input."""
    try:
        for raw in sys.stdin:
            words = raw.split()
            if not words:
                continue
            verb, count = words[0].lower(), words[1] if len(words) > 1 else "1"
            try:
                if verb in ("d", "drop"):
                    simulator.drop(int(count))
                elif verb in ("r", "remove"):
                    simulator.remove(int(count))
                elif verb in ("t", "tare"):
                    simulator.tare()
                elif verb in ("p", "put"):
                    simulator.put(float(count))
                elif verb in ("q", "quit", "exit"):
                    stop.set()
                    return
                else:
                    say("commands: drop [N], remove [N], tare, put GRAMS, quit")
                    continue
            except ValueError:
                say(f"not a number: {count!r}")
                continue
            say(f"bin: {simulator.net_grams:.2f} g net")
    except (OSError, ValueError):
        return  # no usable standard input (a service, or under a test runner)

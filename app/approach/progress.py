"""A progress bar on standard error for long experiments."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Redraws in place on a terminal; elsewhere prints a line every tenth of the way."""

    def __init__(self, label: str, unit: str, stream: TextIO | None = None) -> None:
        self.label, self.unit = label, unit
        self.stream = stream or sys.stderr
        self.started = time.monotonic()
        self._last_tenth = -1

    def __call__(self, done: int, total: int) -> None:
        share = done / total
        elapsed = time.monotonic() - self.started
        left = elapsed / share - elapsed if share > 0 else 0.0
        bar = "#" * int(share * 30)
        line = (
            f"{self.label} [{bar:<30}] {share:4.0%} {done}/{total} {self.unit}, "
            f"{elapsed:.0f} s, about {left:.0f} s left"
        )
        if self.stream.isatty():
            self.stream.write("\r" + line + ("\n" if done == total else ""))
        elif int(share * 10) != self._last_tenth or done == total:
            self._last_tenth = int(share * 10)
            self.stream.write(line + "\n")
        self.stream.flush()

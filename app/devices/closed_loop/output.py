"""The closed loop's result as the command line prints it: a line per window."""

from __future__ import annotations

from typing import Any

from app.devices.closed_loop.loop import WindowRecord


def describe_behaviour(parameters: list[dict[str, Any]]) -> str:
    """A behaviour in words, e.g. 'Supportive, 1.2 m, 0.1 m/s'."""
    return ", ".join(str(p["label"]) for p in parameters)


def format_window(record: WindowRecord) -> str:
    """One line per window for the command line."""

    def mmss(seconds: float) -> str:
        return f"{int(seconds) // 60}:{int(seconds) % 60:02d}"

    return (
        f"  window {record.index + 1:>2}  {mmss(record.start):>5}-{mmss(record.end):<5}  "
        f"{describe_behaviour(record.behaviour):<40} {record.pencils:>3} pencils "
        f"(server total {record.exercise_total})"
    )

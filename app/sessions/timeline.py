"""What the dashboard draws, computed from the log: levels over time, rewards, time per level."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from app.adaptation.mitsunaga import learned_values
from app.adaptation.space import Space
from app.sessions.entry_types import MARKS


class _SessionClock:
    """Session time (pauses left out) of the log's entries, followed entry by entry."""

    def __init__(self) -> None:
        self.started: datetime | None = None
        self.paused_since: datetime | None = None
        self.paused = 0.0

    def see(self, entry: Any) -> None:
        if entry.type == "started":
            self.started = entry.at
        elif entry.type == "paused":
            self.paused_since = entry.at
        elif entry.type == "resumed" and self.paused_since is not None:
            self.paused += (entry.at - self.paused_since).total_seconds()
            self.paused_since = None

    def active(self, at: datetime) -> float | None:
        if self.started is None:
            return None
        end = self.paused_since or at
        return max(0.0, (end - self.started).total_seconds() - self.paused)


def timeline(space: Space, events: list[Any], elapsed: float) -> dict[str, Any]:
    """Levels over session time (trial windows marked), rewards, and seconds at each level.

    ``events`` are log entries (with ``type`` and ``data``) in order; ``elapsed`` is the
    session time reached, where the last segment ends.
    """
    changes = [e.data for e in events if e.type == "behaviour_changed"]
    segments = []
    for i, change in enumerate(changes):
        end = changes[i + 1]["active_seconds"] if i + 1 < len(changes) else elapsed
        segments.append(
            {
                "start": change["active_seconds"],
                "end": max(end, change["active_seconds"]),
                "behaviour": change["behaviour"],
                "reason": change["reason"],
            }
        )
    for s in segments:
        s["labels"] = space.labels(s["behaviour"])
    # Seconds per histogram bin: a level of an ordinal parameter, a step-wide range of a
    # continuous one; every bin is present, so an empty bar shows as 0.
    seconds: dict[str, dict[str, float]] = {}
    for p in space.parameters:
        seconds[p.name] = {b.key: 0.0 for b in p.bins()}
        for s in segments:
            key = p.bin_key(s["behaviour"][p.name])
            seconds[p.name][key] += s["end"] - s["start"]
    windows = [
        {
            k: e.data[k]
            for k in ("index", "start", "end", "behaviour", "trial", "exercises", "rate", "reward")
        }
        | {"told": e.data["told"], "adapting": e.data["adapting"]}
        # Scored from motion capture (Mitsunaga 2008): the body signals behind the reward.
        | {k: e.data[k] for k in ("movement_mm", "gaze_fraction", "pose_points") if k in e.data}
        for e in events
        if e.type == "window_closed"
    ]
    # Table II's learned value of a continuous parameter: its mean over the last quarter.
    continuous = [p.name for p in space.parameters if p.trace == "line"]
    learned = None
    if continuous and segments and elapsed > 0:
        means = learned_values([(s["start"], s["behaviour"]) for s in segments], elapsed)
        learned = {name: means[name] for name in continuous}
    marks = []
    clock = _SessionClock()
    for e in events:
        clock.see(e)
        if e.type in MARKS:
            marks.append(
                {"type": e.type, "at": e.at, "active_seconds": clock.active(e.at), "data": e.data}
            )
    return {
        "elapsed": elapsed,
        "parameters": space.display(),
        "segments": segments,
        "windows": windows,
        "seconds_at_level": seconds,
        "learned": learned,
        "marks": marks,
    }

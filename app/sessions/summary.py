"""A session's summary columns: what the list shows, kept beside the state as entries append.

The list of sessions reads these columns instead of replaying every log, so its time does not
grow with history; the migration that adds them (0004) fills them by the same rules.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime
from typing import Any

from app.adaptation.pose import LATE_SECONDS
from app.sessions.entry_types import ENDINGS


def window_ends_at(state: dict[str, Any]) -> datetime | None:
    """When the running window closes (the next thing a live session's clock must do)."""
    if state["status"] != "running" or state["started"] is None:
        return None
    end = min((state["window_index"] + 1) * state["window_seconds"], state["session_seconds"])
    if state.get("scored_by_pose"):
        end += LATE_SECONDS  # a behaviour waits for motion capture's late frames (pose.py)
    return datetime.fromtimestamp(state["started"] + state["paused_total"] + end, UTC)


def active_seconds(state: dict[str, Any]) -> float:
    """Session time reached at the session's clock, pauses left out (as the machine counts it)."""
    if state["started"] is None or state["clock"] is None:
        return 0.0
    paused = state["paused_total"]
    if state["paused_since"] is not None:
        paused += state["clock"] - state["paused_since"]
    return min(max(0.0, state["clock"] - state["started"] - paused), state["session_seconds"])


def from_state(state: dict[str, Any]) -> dict[str, Any]:
    """The columns that follow the stored state."""
    return {
        "windows_closed": state["window_index"],
        "active_seconds": active_seconds(state),
        "window_ends_at": window_ends_at(state),
    }


def from_entry(type: str, at: datetime, data: dict[str, Any]) -> dict[str, Any]:
    """The columns one log entry sets (a later entry overwrites an earlier one's)."""
    if type == "started":
        return {"started_at": at}
    if type in ENDINGS:
        return {"ended_at": at}
    if type == "behaviour_changed":
        return {"behaviour": data["behaviour"]}  # where the robot is, then settled
    return {}


def summary_of_log(
    state: dict[str, Any], entries: Iterable[tuple[str, datetime, dict[str, Any]]]
) -> dict[str, Any]:
    """Every summary column of a stored session, from its state and its whole log."""
    summary: dict[str, Any] = {"started_at": None, "ended_at": None, "behaviour": None}
    for type, at, data in entries:
        summary.update(from_entry(type, at, data))
    return summary | from_state(state)

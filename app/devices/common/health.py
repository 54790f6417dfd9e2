"""A bridge's health reports: each problem logged as it starts and ends, the health sent then.

The bridge's reading thread watches its problems; a report is due when their kinds change and
every ``every_seconds``. The sender thread gives the health to the bridge's hook (the dashboard,
a health file), so a slow server never stalls reading.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any


def log_problem_changes(log: logging.Logger, before: dict[str, str], now: dict[str, str]) -> bool:
    """Log each problem as it starts and as it ends; True if the kinds of problem changed."""
    for kind, problem in now.items():
        if kind not in before:
            log.warning("health: %s", problem)
    for kind, problem in before.items():
        if kind not in now:
            log.info("health: resolved: %s", problem)
    return now.keys() != before.keys()


def health_status(problems: dict[str, str], *, errors: set[str]) -> dict[str, Any]:
    """A health's ok, status (error if a problem is of an ``errors`` kind) and problems."""
    worst = "error" if problems.keys() & errors else "warning"
    return {
        "ok": not problems,
        "status": worst if problems else "ok",
        "problems": list(problems.values()),
    }


class HealthReports:
    """When a bridge's health is due to be sent, and what the last report said was waiting."""

    def __init__(self, log: logging.Logger) -> None:
        self.log = log
        self.due = threading.Event()
        self.problems: dict[str, str] = {}
        self.last_due_at = -1e9  # when a report was last made due
        self.told_pending = 0  # what the last report sent said was waiting in the spool

    def watch(self, problems: dict[str, str], now: float, *, every_seconds: float) -> bool:
        """Log each problem as it starts and ends; True if that makes a report due."""
        changed = log_problem_changes(self.log, self.problems, problems)
        self.problems = problems
        if changed or now - self.last_due_at >= every_seconds:
            self.last_due_at = now
            self.due.set()
            return True
        return False

    def report(
        self,
        hook: Callable[[dict[str, Any]], Any] | None,
        health: Callable[[], dict[str, Any]],
    ) -> Any:
        """Send the health that is due to ``hook`` (none: nothing to do); the hook's answer."""
        self.due.clear()
        if hook is None:
            return None
        return self.send(hook, health())

    def send(self, hook: Callable[[dict[str, Any]], Any], health: dict[str, Any]) -> Any:
        """Give ``health`` to ``hook``; its answer, or None if it failed (logged)."""
        try:
            return hook(health)
        except Exception as exc:  # a health hook must never stop the bridge
            self.log.warning("the health hook failed: %s", exc)
            return None
        finally:  # once the report is sent (or given up on), as a bridge's delivered() reads it
            self.told_pending = health["spool"]["pending"]

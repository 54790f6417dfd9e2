"""Logging for a device's command: timestamped lines on standard error, its logger's level."""

from __future__ import annotations

import logging

FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def configure_logging(
    logger: str, level: int, *, fmt: str = FORMAT, datefmt: str | None = None
) -> None:
    """Log ``logger`` at ``level``; a root handler only if the program has none yet."""
    if not logging.getLogger().handlers:
        logging.basicConfig(format=fmt, datefmt=datefmt)
    logging.getLogger(logger).setLevel(level)


def log_problem_changes(log: logging.Logger, before: dict[str, str], now: dict[str, str]) -> bool:
    """Log each problem as it starts and as it ends; True if the kinds of problem changed."""
    for kind, problem in now.items():
        if kind not in before:
            log.warning("health: %s", problem)
    for kind, problem in before.items():
        if kind not in now:
            log.info("health: resolved: %s", problem)
    return now.keys() != before.keys()

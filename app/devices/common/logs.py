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

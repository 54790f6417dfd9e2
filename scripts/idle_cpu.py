"""The idle server's CPU: N live sessions, with or without a dashboard stream each, no events.

Starts a server as `attune bench ingest` does (SQLite, one worker), creates the live
sessions, opens the streams, waits for the first windows to close, then reads the server's
CPU over S seconds. Usage: python scripts/idle_cpu.py [N] [S] [--no-streams]
"""

from __future__ import annotations

import contextlib
import sys
import tempfile
import time
from pathlib import Path

from app.bench.ingest import PASSWORD, USERNAME, Streams, attune_server, live_sessions, sign_in


def main(count: int, seconds: float, streams: bool) -> None:
    with (
        tempfile.TemporaryDirectory(prefix="attune-idle-") as tmp,
        attune_server(None, 1, Path(tmp)) as server,
    ):
        headers = sign_in(server.url, USERNAME, PASSWORD)
        sessions = live_sessions(server.url, headers, count)
        with Streams(server.url, headers, sessions) if streams else contextlib.nullcontext():
            time.sleep(5.0)  # the streams' first reads, and the first ticks
            before, began = server.cpu() or 0.0, time.perf_counter()
            time.sleep(seconds)
            cpu, wall = (server.cpu() or 0.0) - before, time.perf_counter() - began
    opened = "a stream each" if streams else "no streams"
    print(f"{count} live sessions, {opened}, no events: {100 * cpu / wall:.1f} % of a core")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(
        int(args[0]) if args else 200,
        float(args[1]) if len(args) > 1 else 30.0,
        "--no-streams" not in sys.argv,
    )

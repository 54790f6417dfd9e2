"""``attune mocap bridge``: a capture system's frames to a session."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import threading
from typing import TYPE_CHECKING, Any

from app.arguments import non_negative_float, output_file, positive_float, positive_int, server_url
from app.devices.common.logs import configure_logging
from app.devices.common.process import EXIT_USAGE as EXIT_USAGE  # re-exported: callers read it here
from app.devices.common.process import run_alone, run_device_bridge
from app.devices.common.spool import SpoolError
from app.devices.mocap.bridge_settings import BridgeSettings
from app.devices.mocap.frames import FrameError, read_frames
from app.devices.mocap.spool import MocapSpool

if TYPE_CHECKING:
    from app.devices.mocap.bridge import MocapBridge
    from app.devices.mocap.sources import FrameSource


def add_bridge_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``attune mocap bridge``."""
    parser.description = parser.description or (
        "Post a motion-capture system's frames of the person's and the robot's foreheads to a "
        "mitsunaga-proxemics session, stamped in the server's time, in idempotent batches "
        "spooled while the server cannot be reached. Frames come from a Lab Streaming Layer "
        "stream (--lsl-stream; pip install 'attune[mocap]') of six channels: the person's x, "
        "y (mm) and heading (radians counter-clockwise from x), then the robot's; or from a "
        "recorded file (--replay: JSON lines or CSV, docs/mitsunaga.md). Exit codes: 0 "
        "stopped (Ctrl-C, SIGTERM) or the replay delivered, 1 the source failed while "
        "running (the LSL stream lost), 2 it cannot start: bad arguments, or a replay file, "
        "LSL stream (none of that name within --lsl-timeout), pylsl or spool it cannot open, "
        "3 the server refused the token or session (stopping, the spool kept)."
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--lsl-stream", metavar="NAME", help="read the LSL stream of this name")
    source.add_argument("--replay", metavar="FILE", help="replay recorded frames from FILE")
    parser.add_argument("--server", required=True, type=server_url, help="clinic server URL")
    parser.add_argument("--session", required=True, type=positive_int, help="session id")
    parser.add_argument(
        "--token",
        default=os.environ.get("ATTUNE_MOCAP_TOKEN"),
        help="the session's mocap token (default: $ATTUNE_MOCAP_TOKEN)",
    )
    parser.add_argument(
        "--spool", help="spool file (default: mocap-spool-session-ID.jsonl in this folder)"
    )
    parser.add_argument(
        "--speed",
        type=non_negative_float,
        default=1.0,
        help="--replay only: play at this many times real time (default 1; 0: as fast as it "
        "posts, for a simulated-clock session). Stamps keep the recorded spacing",
    )
    parser.add_argument(
        "--batch-seconds",
        type=positive_float,
        default=BridgeSettings.batch_seconds,
        help="capture time per batch, seconds (default 0.5: well inside the server's 2 s "
        "for late frames)",
    )
    parser.add_argument(
        "--lsl-timeout",
        type=positive_float,
        default=10.0,
        help="--lsl-stream only: seconds to look for the stream (default 10)",
    )
    parser.add_argument(
        "--health-file", type=output_file, help="write the bridge's health as JSON to this file"
    )
    parser.add_argument("--verbose", "-v", action="store_true", help="log every batch")


def open_source(args: argparse.Namespace) -> FrameSource:
    """The frame source the arguments name; FrameError/SourceError if it cannot be opened."""
    from app.devices.mocap.sources import LslSource, ReplaySource

    if args.replay:
        return ReplaySource(read_frames(args.replay), name=args.replay, speed=args.speed)
    if args.speed != 1.0:
        raise ValueError("--speed applies to --replay only: a live stream plays as it comes")
    return LslSource(args.lsl_stream, timeout=args.lsl_timeout)


def open_bridge(args: argparse.Namespace) -> MocapBridge:
    """A bridge as the arguments describe it; errors for arguments that cannot work."""
    # The bridge and its HTTP client are this command's, not every `attune` start's.
    from app.devices.common.server_clock import ServerClock
    from app.devices.mocap.bridge import MocapBridge, health_file_writer
    from app.devices.mocap.poster import PosePoster

    if not args.token:
        raise ValueError("give the session's mocap token with --token or $ATTUNE_MOCAP_TOKEN")
    source = open_source(args)
    spool = MocapSpool(
        args.spool or f"mocap-spool-session-{args.session}.jsonl", session_id=args.session
    )
    batch = args.batch_seconds
    poster = PosePoster(args.server, args.session, args.token)
    write = health_file_writer(args.health_file) if args.health_file else None

    def on_health(health: dict[str, Any]) -> None:
        """The health to the dashboard, and to the health file if one was named."""
        if write is not None:
            write(health)
        poster.post_health(health)

    return MocapBridge(
        source=source,
        poster=poster,
        spool=spool,
        server_clock=ServerClock(),
        settings=BridgeSettings(batch_seconds=batch, flush_seconds=batch),
        on_health=on_health,
    )


def bridge_main(args: argparse.Namespace, *, stop: threading.Event | None = None) -> int:
    """Run ``attune mocap bridge``; returns the exit code (0, 1 source, 2 usage, 3 refused)."""
    from app.devices.mocap.sources import SourceError

    configure_logging("attune.mocap", logging.DEBUG if args.verbose else logging.INFO)
    return run_device_bridge(
        "attune mocap bridge",
        lambda: open_bridge(args),
        (FrameError, SourceError, SpoolError, ValueError, OSError),
        stop,
    )


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """``attune mocap bridge``."""
    mocap = subparsers.add_parser("mocap", help="motion capture: the bridge to a session")
    actions = mocap.add_subparsers(dest="mocap", metavar="ACTION", required=True)
    bridge = actions.add_parser(
        "bridge", help="post a capture system's pose frames (LSL or a replay file) to a session"
    )
    add_bridge_arguments(bridge)
    bridge.set_defaults(run=bridge_main)


def main(argv: list[str] | None = None) -> int:
    """``python -m app.devices.mocap.cli ...``: the bridge as a program of its own."""
    return run_alone("attune mocap bridge", add_bridge_arguments, bridge_main, argv)


if __name__ == "__main__":
    sys.exit(main())

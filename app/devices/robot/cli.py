"""``attune robot simulate``: a simulated robot that follows a session's command.

``add_commands(subparsers)`` registers the ``robot`` group on the ``attune`` command line.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import threading

from app.arguments import positive_float, positive_int, server_url
from app.devices.common.logs import configure_logging
from app.devices.common.process import run_alone, stop_on_sigterm

EXIT_USAGE = 2


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``attune robot simulate``."""
    parser.description = parser.description or (
        "A simulated robot: polls a session's robot command and logs what it would do (move "
        "to the distance at the speed, say the style's lines) whenever the behaviour changes, "
        "and reports the command it performs to the session's robot-status every 2 s. "
        "Exit codes: 0 the session ended (or Ctrl-C), 2 bad arguments, 3 the server refused "
        "the token or session."
    )
    parser.add_argument("--server", required=True, type=server_url, help="clinic server URL")
    parser.add_argument("--session", required=True, type=positive_int, help="session id")
    parser.add_argument(
        "--token",
        default=os.environ.get("ATTUNE_ROBOT_TOKEN"),
        help="the session's robot token (default: $ATTUNE_ROBOT_TOKEN; one that starts with "
        "'-' is given as --token=TOKEN)",
    )
    parser.add_argument(
        "--poll", type=positive_float, default=1.0, help="seconds between reads (default 1)"
    )


def robot_main(
    args: argparse.Namespace,
    *,
    stop: threading.Event | None = None,
) -> int:
    """Run ``attune robot simulate``; returns the exit code (0, 2 usage, 3 refused)."""
    if not args.token:
        print(
            "attune robot simulate: error: give the session's robot token with --token or "
            "$ATTUNE_ROBOT_TOKEN",
            file=sys.stderr,
        )
        return EXIT_USAGE
    configure_logging(
        "attune.robot", logging.INFO, fmt="%(asctime)s %(message)s", datefmt="%H:%M:%S"
    )
    # The simulator and its HTTP client are this command's, not every `attune` start's.
    from app.devices.robot.simulator import EXIT_OK, RobotSimulator

    stop = stop_on_sigterm(stop)
    robot = RobotSimulator(args.server, args.session, args.token, poll_seconds=args.poll)
    try:
        return robot.run(stop)
    except KeyboardInterrupt:
        return EXIT_OK


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """``attune robot simulate``."""
    robot = subparsers.add_parser("robot", help="the robot: a simulator that follows a session")
    robots = robot.add_subparsers(dest="robot", metavar="ACTION", required=True)
    simulator = robots.add_parser(
        "simulate",
        help="follow a session's robot command and log what the robot would do",
    )
    add_robot_arguments(simulator)
    simulator.set_defaults(run=robot_main)


def run_robot(argv: list[str] | None = None) -> int:
    """``attune robot simulate`` as a program of its own."""
    return run_alone("attune robot simulate", add_robot_arguments, robot_main, argv)


if __name__ == "__main__":
    sys.exit(run_robot())

"""``attune scale simulate`` and ``attune scale bridge``: the balance's simulator and its bridge.

``add_commands(subparsers)`` registers the ``scale`` group on the ``attune`` command line;
``python -m app.devices.scale.cli bridge ...`` runs one on its own.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

from app.arguments import non_negative_float, positive_float, positive_int, server_url
from app.devices.common.logs import configure_logging
from app.devices.common.process import EXIT_USAGE, run_alone, run_device_bridge
from app.devices.common.serial_port import check_device_exists, open_port, open_pty_pair
from app.devices.common.serial_settings import (
    SerialSettings,
    add_serial_arguments,
    serial_settings,
)
from app.devices.common.spool import SpoolError
from app.devices.scale.bridge_settings import BridgeSettings
from app.devices.scale.console import console
from app.devices.scale.counter import MAX_PENCILS_PER_EVENT, CounterSettings, ExerciseCounter
from app.devices.scale.links import Link, PtyLink, SerialLink, TcpListenLink
from app.devices.scale.scout_pro import MAX_INTERVAL, UNITS, AutoPrintMode
from app.devices.scale.simulator import ScaleSimulator, SimulatorSettings
from app.devices.scale.spool import ScaleSpool

if TYPE_CHECKING:
    from app.devices.scale.bridge import ScaleBridge

DEFAULT_PENCIL_GRAMS = 6.2


def pencils_per_step(text: str) -> int:
    """A --max-pencils value: a whole number, 1 to the server's limit for one event."""
    value = positive_int(text)
    if value > MAX_PENCILS_PER_EVENT:
        raise argparse.ArgumentTypeError(
            f"{text} is more than {MAX_PENCILS_PER_EVENT} (the server's limit per event)"
        )
    return value


# attune scale bridge ---------------------------------------------------------------------


def add_bridge_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``attune scale bridge``."""
    parser.description = parser.description or (
        "Read an OHAUS Scout Pro balance on RS232 and post each pencil dropped into the bin "
        "as an exercise of a session. Events wait in a spool file while the server cannot be "
        "reached. Exit codes: 0 stopped, 1 the serial port failed, 2 bad arguments (a --serial "
        "path that does not exist among them), 3 the server refused the token or session."
    )
    parser.add_argument(
        "--serial",
        required=True,
        metavar="DEVICE_OR_URL",
        help="the balance's port: /dev/ttyUSB0, a pty, or a pyserial URL (socket://HOST:PORT)",
    )
    add_serial_arguments(parser)
    parser.add_argument("--server", required=True, type=server_url, help="clinic server URL")
    parser.add_argument("--session", required=True, type=positive_int, help="session id")
    parser.add_argument(
        "--token",
        default=os.environ.get("ATTUNE_SCALE_TOKEN"),
        help="the session's scale token (default: $ATTUNE_SCALE_TOKEN; one that starts with "
        "'-' is given as --token=TOKEN)",
    )
    weight = parser.add_mutually_exclusive_group()
    weight.add_argument(
        "--pencil-grams",
        type=positive_float,
        help=f"grams per pencil (default: the spool's calibration, else {DEFAULT_PENCIL_GRAMS})",
    )
    weight.add_argument(
        "--calibrate",
        type=positive_int,
        metavar="N",
        help="weigh N pencils put into the empty, tared bin to learn the pencil weight",
    )
    parser.add_argument(
        "--spool", help="spool file (default: scale-spool-session-ID.jsonl in this folder)"
    )
    parser.add_argument(
        "--poll",
        type=non_negative_float,
        default=BridgeSettings.poll_seconds,
        help="send P this often, seconds (default 0.5; 0: rely on the balance's auto-print)",
    )
    parser.add_argument(
        "--stable-readings",
        type=positive_int,
        default=CounterSettings.stable_readings,
        help="consecutive stable readings before a weight counts (default 3)",
    )
    parser.add_argument(
        "--hold-seconds",
        type=non_negative_float,
        default=CounterSettings.hold_seconds,
        help="and for at least this long (default 0.5)",
    )
    parser.add_argument(
        "--max-pencils",
        type=pencils_per_step,
        default=CounterSettings.max_pencils_per_step,
        help="more pencils than this at once is not an exercise (default 10, at most 50)",
    )
    parser.add_argument(
        "--retry-seconds",
        type=positive_float,
        default=BridgeSettings.retry_seconds,
        help="first wait before resending to an unreachable server (default 1, doubling to 30)",
    )
    parser.add_argument(
        "--silent-after",
        type=positive_float,
        default=BridgeSettings.silent_seconds,
        help="report the scale silent after this many seconds (default 5)",
    )
    parser.add_argument(
        "--unstable-after",
        type=positive_float,
        default=BridgeSettings.unstable_seconds,
        help="report the scale unstable after this many seconds (default 30)",
    )
    parser.add_argument("--verbose", "-v", action="store_true", help="log every decision")


def open_bridge(args: argparse.Namespace) -> ScaleBridge:
    """A bridge as the arguments describe it; SpoolError/ValueError for ones that cannot work."""
    # The bridge and its HTTP client are this command's, not every `attune` start's.
    from app.devices.common.server_clock import ServerClock
    from app.devices.scale.bridge import ScaleBridge
    from app.devices.scale.poster import ExercisePoster

    if not args.token:
        raise ValueError("give the session's scale token with --token or $ATTUNE_SCALE_TOKEN")
    check_device_exists("--serial", args.serial)
    line: SerialSettings = serial_settings(args)
    if args.poll > 0:
        # A read waits at most until the next poll is due.
        line = dataclasses.replace(line, timeout=min(line.timeout, args.poll))
    spool = ScaleSpool(
        args.spool or f"scale-spool-session-{args.session}.jsonl", session_id=args.session
    )
    pencil = args.pencil_grams or spool.pencil_grams or DEFAULT_PENCIL_GRAMS
    if args.pencil_grams and args.pencil_grams != spool.pencil_grams:
        spool.note(pencil_grams=args.pencil_grams)
    counter = ExerciseCounter(
        CounterSettings(
            pencil_grams=pencil,
            stable_readings=args.stable_readings,
            hold_seconds=args.hold_seconds,
            max_pencils_per_step=args.max_pencils,
        ),
        baseline=spool.baseline_grams,
    )
    poster = ExercisePoster(args.server, args.session, args.token)
    bridge = ScaleBridge(
        open_port=lambda: open_port(args.serial, line),
        poster=poster,
        spool=spool,
        counter=counter,
        settings=BridgeSettings(
            poll_seconds=args.poll,
            retry_seconds=args.retry_seconds,
            max_retry_seconds=max(30.0, args.retry_seconds),
            silent_seconds=args.silent_after,
            unstable_seconds=args.unstable_after,
        ),
        server_clock=ServerClock(),
        on_health=poster.post_health,
    )
    if args.calibrate:
        bridge.calibrate(args.calibrate)
    return bridge


def bridge_main(args: argparse.Namespace, *, stop: threading.Event | None = None) -> int:
    """Run ``attune scale bridge``; returns the exit code (0, 1 serial, 2 usage, 3 refused)."""
    configure_logging("attune.scale", logging.DEBUG if args.verbose else logging.INFO)
    return run_device_bridge(
        "attune scale bridge", lambda: open_bridge(args), (SpoolError, ValueError, OSError), stop
    )


# attune scale simulate -------------------------------------------------------------------


def _auto_print(text: str) -> AutoPrintMode:
    if text in ("off", "stable", "continuous"):
        return text
    if text.isdigit() and 1 <= int(text) <= MAX_INTERVAL:
        return int(text)
    raise argparse.ArgumentTypeError(
        f"{text!r}: use off, stable, continuous or an interval of 1-{MAX_INTERVAL} seconds"
    )


def _host_port(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT")
    return host or "127.0.0.1", int(port)


def add_simulator_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``attune scale simulate``."""
    parser.description = parser.description or (
        "A simulated OHAUS Scout Pro balance on a serial line. Without --port or --listen it "
        "makes a pty pair and prints the path for the bridge's --serial. Type 'drop [N]', "
        "'remove [N]', 'tare', 'put GRAMS' or 'quit' on its standard input."
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--port", metavar="PTY_OR_URL", help="serial device, pty or pyserial URL to talk on"
    )
    where.add_argument(
        "--listen",
        type=_host_port,
        metavar="HOST:PORT",
        help="serve on a TCP port; the bridge uses --serial socket://HOST:PORT",
    )
    add_serial_arguments(parser)
    d = SimulatorSettings()
    parser.add_argument(
        "--pencil-grams", type=positive_float, default=d.pencil_grams, help="grams per pencil (6.2)"
    )
    parser.add_argument(
        "--noise-sd", type=non_negative_float, default=d.noise_sd, help="weight noise sd, g (0.02)"
    )
    parser.add_argument(
        "--settle-seconds",
        type=non_negative_float,
        default=d.settle_seconds,
        help="readings are unstable this long after a change (1.5)",
    )
    parser.add_argument(
        "--auto-print",
        type=_auto_print,
        default=d.auto_print,
        help="off, stable, continuous or N seconds (default off: prints on P)",
    )
    parser.add_argument("--stable-only", action="store_true", help="print stable readings only")
    parser.add_argument("--unit", choices=UNITS, default=d.unit, help="unit (default g)")
    parser.add_argument("--seed", type=int, default=None, help="noise seed")
    parser.add_argument(
        "--drop-every", type=positive_float, default=None, help="drop a pencil every S seconds"
    )
    parser.add_argument(
        "--duration", type=positive_float, default=None, help="stop after S seconds"
    )


def simulator_main(
    args: argparse.Namespace,
    *,
    stop: threading.Event | None = None,
    say: Callable[[str], None] = lambda text: print(text, flush=True),
) -> int:
    """Run ``attune scale simulate``; returns the exit code."""
    try:
        settings = SimulatorSettings(
            pencil_grams=args.pencil_grams,
            noise_sd=args.noise_sd,
            settle_seconds=args.settle_seconds,
            auto_print=args.auto_print,
            stable_only=args.stable_only,
            unit=args.unit,
            seed=args.seed,
        )
        line_settings = serial_settings(args)
    except ValueError as exc:
        say(f"attune scale simulate: error: {exc}")
        return EXIT_USAGE
    stop = stop or threading.Event()
    link: Link
    try:
        if args.listen:
            tcp = TcpListenLink(*args.listen)
            link, where = tcp, f"listening on {tcp.url}"
            hint = tcp.url
        elif args.port:
            check_device_exists("--port", args.port)
            link = SerialLink(open_port(args.port, replace(line_settings, timeout=0.02)))
            where = hint = args.port
        else:
            master, slave, path = open_pty_pair()
            link, where, hint = PtyLink(master, slave), f"on pty {path}", path
    except (OSError, ValueError) as exc:
        say(f"attune scale simulate: error: cannot open the line: {exc}")
        return EXIT_USAGE
    simulator = ScaleSimulator(link, settings)
    say(f"Simulated Scout Pro {where}")
    say(f"  bridge: attune scale bridge --serial {hint} --server URL --session ID --token TOKEN")
    threading.Thread(target=console, args=(simulator, stop, say), daemon=True).start()
    started = time.monotonic()
    next_drop = started + (args.drop_every or 0)
    try:
        simulator.start()
        while not stop.wait(0.05):
            now = time.monotonic()
            if args.duration and now - started >= args.duration:
                break
            if args.drop_every and now >= next_drop:
                next_drop += args.drop_every
                simulator.drop()
    except KeyboardInterrupt:
        pass
    finally:
        simulator.close()
    return 0


# The command line ------------------------------------------------------------------------


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """``attune scale simulate`` and ``attune scale bridge``."""
    scale = subparsers.add_parser("scale", help="the weighing scale: a simulator and the bridge")
    scales = scale.add_subparsers(dest="scale", metavar="ACTION", required=True)
    simulator = scales.add_parser(
        "simulate",
        help="behave like an OHAUS Scout Pro on a serial port (a pty or a pyserial URL)",
    )
    add_simulator_arguments(simulator)
    simulator.set_defaults(run=simulator_main)
    bridge = scales.add_parser(
        "bridge",
        help="read a balance on a serial port and post its exercises to a session",
    )
    add_bridge_arguments(bridge)
    bridge.set_defaults(run=bridge_main)


def run_bridge(argv: list[str] | None = None) -> int:
    """``attune scale bridge`` as a program of its own."""
    return run_alone("attune scale bridge", add_bridge_arguments, bridge_main, argv)


def run_simulator(argv: list[str] | None = None) -> int:
    """``attune scale simulate`` as a program of its own."""
    return run_alone("attune scale simulate", add_simulator_arguments, simulator_main, argv)


def main(argv: list[str] | None = None) -> int:
    """``python -m app.devices.scale.cli simulate|bridge ...``."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["bridge"]:
        return run_bridge(args[1:])
    if args[:1] == ["simulate"]:
        return run_simulator(args[1:])
    print("usage: python -m app.devices.scale.cli {simulate,bridge} ...", file=sys.stderr)
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())

"""The session and cohort options that simulations and benchmarks share."""

from __future__ import annotations

import argparse

from app.adaptation.gate import GATE_MODES
from app.adaptation.learners import LEARNERS
from app.adaptation.protocols import PROTOCOLS
from app.arguments import CommandError, non_negative_int, positive_float
from app.simulation.cohorts import BUILTIN, Cohort, builtin_cohort, load_cohort_file
from app.simulation.session import SessionSettings

LEARNER_HELP = "learners:\n" + "\n".join(
    f"  {name:<14} {cls.summary_line}" for name, cls in LEARNERS.items()
)


def add_cohort_options(parser: argparse.ArgumentParser) -> None:
    cohort = parser.add_mutually_exclusive_group()
    cohort.add_argument("--cohort", choices=BUILTIN, help="built-in cohort (default tapus2008)")
    cohort.add_argument("--cohort-file", metavar="FILE", help="cohort described in a JSON file")


def add_session_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--protocol", default="tapus-exp1", choices=sorted(PROTOCOLS), help="protocol to run"
    )
    parser.add_argument("--seed", type=non_negative_int, default=7, help="random seed (default 7)")
    parser.add_argument(
        "--minutes", type=positive_float, default=15.0, help="session length (default 15)"
    )
    parser.add_argument(
        "--window",
        type=positive_float,
        default=30.0,
        metavar="SECONDS",
        help="adaptation window length in seconds (default 30)",
    )
    parser.add_argument(
        "--gate", choices=GATE_MODES, default="auto", help="adaptation gate (default auto)"
    )
    parser.add_argument(
        "--threshold",
        type=positive_float,
        help="exercises per minute at or above which a fixed gate holds the behaviour",
    )
    add_cohort_options(parser)


def add_session_command(
    actions: argparse._SubParsersAction, name: str, help: str
) -> argparse.ArgumentParser:
    """A command that simulates sessions: the session options, the learners after its help."""
    parser = actions.add_parser(
        name, help=help, epilog=LEARNER_HELP, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_session_options(parser)
    return parser


def cohort_from(args: argparse.Namespace) -> Cohort:
    if args.cohort_file:
        return load_cohort_file(args.cohort_file)
    return builtin_cohort(args.cohort or "tapus2008")


def session_settings(args: argparse.Namespace) -> SessionSettings:
    if args.gate == "fixed" and args.threshold is None:
        raise CommandError("--gate fixed needs --threshold (exercises per minute)")
    if args.gate != "fixed" and args.threshold is not None:
        raise CommandError("--threshold only applies with --gate fixed")
    return SessionSettings(
        minutes=args.minutes,
        window_seconds=args.window,
        gate_mode=args.gate,
        threshold=args.threshold,
    )

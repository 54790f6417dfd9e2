"""``attune bench``: benchmarks that print figures, each registered by its own module."""

from __future__ import annotations

import argparse
import json

from app.adaptation.learners import LEARNERS, learners_for, unsupported_reason
from app.adaptation.protocol import PERSONALITIES
from app.adaptation.protocols import get_protocol
from app.arguments import CommandError, command_group, positive_int
from app.bench.adaptation import (
    COURSE_DEFAULTS,
    add_course_options,
    add_paper_check,
    course_arguments,
    format_per_patient,
    format_table,
    run_benchmark,
)
from app.bench.approach import add_bench as add_approach_bench
from app.bench.ingest import add_commands as add_ingest_bench
from app.bench.listing import add_commands as add_list_bench
from app.bench.proxemics import bench_main as proxemics_bench_main
from app.cli.session_options import (
    add_session_command,
    add_session_options,
    cohort_from,
    session_settings,
)
from app.simulation.session import SessionSettings


def _options_a_pose_session_ignores(args: argparse.Namespace) -> list[str]:
    """The exercise sessions' options given with a pose protocol, which has no use for them."""
    exercise = SessionSettings()
    defaults = {
        "window": exercise.window_seconds,
        "gate": exercise.gate_mode,
        "threshold": exercise.threshold,
        **COURSE_DEFAULTS,
    }
    return [
        f"--{name.replace('_', '-')}" for name, d in defaults.items() if getattr(args, name) != d
    ]


def cmd_bench_adaptation(args: argparse.Namespace) -> int:
    if get_protocol(args.protocol).reward == "pose":  # Mitsunaga 2008: Table II's figures
        if ignored := _options_a_pose_session_ignores(args):
            raise CommandError(
                f"{', '.join(ignored)}: options of the exercise protocols; {args.protocol} "
                "runs one session per participant, behaviour by behaviour"
            )
        return proxemics_bench_main(args)
    space = get_protocol(args.protocol).space(PERSONALITIES[0])
    if args.learner == "all":
        learners = learners_for(space)
    elif reason := unsupported_reason(args.learner, space, args.protocol):
        raise CommandError(reason)
    else:
        learners = [args.learner]
    results = run_benchmark(
        protocol=args.protocol,
        learners=learners,
        cohort=cohort_from(args),
        patients=args.patients,
        seed=args.seed,
        settings=session_settings(args),
        per_patient=args.per_patient,
        **course_arguments(args),
    )
    if args.json:
        print(json.dumps(results if args.learner == "all" else results[0], indent=2))
        return 0
    print(format_table(results))
    if args.per_patient:
        for result in results:
            print()
            print(format_per_patient(result))
    return 0


def add_commands(commands: argparse._SubParsersAction) -> None:
    """``attune bench adaptation`` here, and the other benchmarks from their modules."""
    benches = command_group(commands, "bench", "benchmarks that print figures", "BENCHMARK")
    adaptation = add_session_command(
        benches, "adaptation", "simulate whole sessions per learner and compare with the oracle"
    )
    adaptation.add_argument(
        "--learner",
        default="all",
        choices=["all", *sorted(LEARNERS)],
        help="learner to measure, or all (default all)",
    )
    adaptation.add_argument(
        "--patients", type=positive_int, default=200, help="simulated patients (default 200)"
    )
    adaptation.add_argument("--json", action="store_true", help="print JSON instead of a table")
    adaptation.add_argument(
        "--per-patient",
        action="store_true",
        help="also show each patient's share of time per level (Tapus Fig. 6-9)",
    )
    add_course_options(adaptation)
    adaptation.set_defaults(run=cmd_bench_adaptation)
    add_ingest_bench(benches)
    add_list_bench(benches)
    add_paper_check(benches, add_session_options)
    add_approach_bench(benches)

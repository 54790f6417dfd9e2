"""`attune approach grid|train`: the paper's experiments with a results JSON and figures."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from app.approach.grid import SCENARIOS
from app.approach.robot import INSIDE_K, PROBLEMS, Approach
from app.arguments import non_negative_int, output_folder, positive_float, positive_int

GRID_DEFAULTS = {"agents": 100, "steps": 10_000}  # Sec. 5.1, the paper's size
# Sec. 5.2 trains 20 agents for 10 000 episodes; these defaults finish in minutes.
TRAIN_DEFAULTS = {"agents": 10, "episodes": 100, "episode_steps": 1000}


class ApproachError(Exception):
    """An experiment that cannot run as asked."""


def write_results(out: Path, name: str, summary: dict[str, Any], draw) -> list[Path]:
    """Write the results JSON and the figures into ``out``, all or nothing."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".attune-", dir=out))
    except OSError as exc:
        raise ApproachError(f"cannot write to {out}: {exc.strerror}") from None
    try:
        summary["figures"] = draw(staging)
        (staging / f"{name}.json").write_text(json.dumps(summary, indent=1) + "\n")
        written = []
        for item in sorted(staging.iterdir()):
            os.replace(item, out / item.name)
            written.append(out / item.name)
        return written
    except OSError as exc:
        raise ApproachError(f"cannot write to {out}: {exc.strerror}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def run_grid(args: argparse.Namespace) -> list[Path]:
    # The experiments, their agents and figures are this command's, not every `attune` start's.
    from app.approach.experiments import grid_experiment
    from app.approach.figures import grid_figures
    from app.approach.progress import ProgressBar

    bar = ProgressBar(f"grid {args.scenario}", "steps")
    summary, _ = grid_experiment(
        args.scenario, agents=args.agents, steps=args.steps, seed=args.seed, on_progress=bar
    )
    return write_results(
        Path(args.out), f"grid-{args.scenario}", summary, lambda d: grid_figures(summary, d)
    )


def approach_from(args: argparse.Namespace) -> Approach:
    given = {
        name: getattr(args, name)
        for name in (
            "uncomfortable_radius",
            "target_radius",
            "disagreement_radius",
            "stop_radius",
            "inside_k",
        )
        if getattr(args, name) is not None
    }
    try:
        return Approach(**given)
    except ValueError as exc:
        raise ApproachError(str(exc)) from None


def run_train(args: argparse.Namespace) -> list[Path]:
    from app.approach.experiments import train_experiment
    from app.approach.figures import train_figures
    from app.approach.progress import ProgressBar

    approach = approach_from(args)
    bar = ProgressBar(f"train {args.env}", "episodes")
    summary, arrays = train_experiment(
        args.env,
        agents=args.agents,
        episodes=args.episodes,
        steps=args.episode_steps,
        seed=args.seed,
        approach=approach,
        on_progress=bar,
    )
    return write_results(
        Path(args.out), f"train-{args.env}", summary, lambda d: train_figures(summary, arrays, d)
    )


def _report(run):
    def command(args: argparse.Namespace) -> int:
        try:
            written = run(args)
        except ApproachError as exc:
            print(f"attune: error: {exc}", file=sys.stderr)
            return 2
        for path in written:
            print(f"wrote {path}")
        return 0

    return command


def add_commands(subparsers) -> None:
    """The ``approach`` command group."""
    approach = subparsers.add_parser(
        "approach",
        help="learning to approach without invading personal space (Millán-Arias et al.)",
    )
    commands = approach.add_subparsers(dest="approach", metavar="EXPERIMENT", required=True)

    grid = commands.add_parser(
        "grid",
        help="Q-learning agents in the proxemics grid world (Sec. 5.1, Fig. 7)",
        description="Trains tabular Q-learning agents (epsilon = alpha = 0.6, gamma = 0.9) in "
        "attune/ProxemicGrid-v0 and writes grid-SCENARIO.json and the Fig. 7 equivalents.",
    )
    grid.add_argument("--scenario", required=True, choices=SCENARIOS, help="the issuer's answer")
    grid.add_argument(
        "--agents", type=positive_int, default=GRID_DEFAULTS["agents"], help="default 100"
    )
    grid.add_argument(
        "--steps", type=positive_int, default=GRID_DEFAULTS["steps"], help="default 10000"
    )
    grid.add_argument("--seed", type=non_negative_int, required=True, help="random seed")
    grid.add_argument(
        "--out", required=True, type=output_folder, metavar="DIR", help="folder for the results"
    )
    grid.set_defaults(run=_report(run_grid))

    train = commands.add_parser(
        "train",
        help="A2C agents approaching the issuer on ship-steering dynamics (Sec. 5.2, Fig. 8-13)",
        description="Trains A2C agents in attune/RobotApproach-v0 (uncomfortable) or "
        "attune/RobotApproachDisagreement-v0 (disagreement), a validation phase after each "
        "training episode, and writes train-ENV.json and the Fig. 8-10 or 11-13 equivalents. "
        "The paper's size: --agents 20 --episodes 10000 (some 3.5 CPU-hours).",
    )
    train.add_argument("--env", required=True, choices=PROBLEMS, help="which problem")
    train.add_argument(
        "--agents", type=positive_int, default=TRAIN_DEFAULTS["agents"], help="default 10"
    )
    train.add_argument(
        "--episodes", type=positive_int, default=TRAIN_DEFAULTS["episodes"], help="default 100"
    )
    train.add_argument(
        "--episode-steps",
        type=positive_int,
        default=TRAIN_DEFAULTS["episode_steps"],
        help="steps per training or validation episode (default 1000, Sec. 5.2)",
    )
    for name, default in (
        ("uncomfortable-radius", 10),
        ("target-radius", 20),
        ("disagreement-radius", 20),
        ("stop-radius", 10),
    ):
        train.add_argument(f"--{name}", type=positive_float, help=f"default {default}")
    train.add_argument(
        "--inside-k",
        choices=INSIDE_K,
        help="K inside the disagreement area, eq. (19): 1/r_d (default, the behaviour the paper "
        "reports) or r_d (as printed)",
    )
    train.add_argument("--seed", type=non_negative_int, required=True, help="random seed")
    train.add_argument(
        "--out", required=True, type=output_folder, metavar="DIR", help="folder for the results"
    )
    train.set_defaults(run=_report(run_train))

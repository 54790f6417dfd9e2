"""Mitsunaga 2008's Table II from simulated participants: deviations before and after learning.

Each learner runs a whole mitsunaga-proxemics session with every participant of a cohort,
through the session machine and the pose scoring. Per parameter: the mean absolute
distance to the preferred value in epsilon units at the start (Table I's values) and of the
learned value (the mean of the last quarter, Table II), and the share of participants whose
learned value lies in their acceptable interval (Fig. 4).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners import learner_class
from app.adaptation.mitsunaga import MITSUNAGA_PROXEMICS, SPACE
from app.bench.proxemics_session import ProxemicsRun, run_proxemics_session
from app.simulation.proxemics_participant import Participant, builtin_cohort, load_cohort

# Table II (deviation in epsilon units, initial -> learned) and Sec. IV (within acceptable).
PAPER = {
    "intimate_distance": {"deviation_initial": 1.8, "deviation_learned": 0.9, "within": 8 / 12},
    "personal_distance": {"deviation_initial": 1.6, "deviation_learned": 1.3, "within": 7 / 12},
    "social_distance": {"deviation_initial": 1.2, "deviation_learned": 1.3, "within": 10 / 12},
    "gaze_meeting_ratio": {"deviation_initial": 2.4, "deviation_learned": 1.0},
    "waiting_time": {"deviation_initial": 1.5, "deviation_learned": 0.8},
    "motion_speed": {"deviation_initial": 1.4, "deviation_learned": 1.1},
}
# Learners that can run six continuous parameters without knowing the answer.
DEFAULT_LEARNERS = ("pgrl", "pgrl-baseline", "response-surface", "random", "fixed")


def table_ii(runs: list[ProxemicsRun]) -> dict[str, dict[str, float]]:
    """Per parameter: deviation_initial, deviation_learned (epsilon units), within_acceptable."""
    initial = SPACE.as_dict(SPACE.initial())
    learned = [r.learned() for r in runs]
    result = {}
    for name in SPACE.names:
        result[name] = {
            "deviation_initial": float(np.mean([r.deviation(initial)[name] for r in runs])),
            "deviation_learned": float(
                np.mean([r.deviation(v)[name] for r, v in zip(runs, learned, strict=True)])
            ),
            "within_acceptable": float(
                np.mean(
                    [
                        r.participant.within(name, v[name])
                        for r, v in zip(runs, learned, strict=True)
                    ]
                )
            ),
        }
    return result


def adapted_at_least_part(runs: list[ProxemicsRun]) -> int:
    """Participants with at least one parameter learned closer than it started and acceptable
    (Sec. VI: "at least part of the learning parameters" for 11 of 12)."""
    initial = SPACE.as_dict(SPACE.initial())
    count = 0
    for r in runs:
        learned = r.learned()
        before, after = r.deviation(initial), r.deviation(learned)
        if any(after[n] < before[n] and r.participant.within(n, learned[n]) for n in SPACE.names):
            count += 1
    return count


def run_bench(
    *,
    learners: list[str],
    participants: list[Participant],
    cohort: str,
    seed: int,
    minutes: float,
    per_participant: bool = False,
) -> list[dict[str, Any]]:
    """One result per learner; every learner meets the same participants with the same seeds."""
    for name in learners:
        learner_class(name)
    results = []
    for name in learners:
        started = time.perf_counter()
        runs = [
            run_proxemics_session(p, name, seed=seed + k, minutes=minutes)
            for k, p in enumerate(participants)
        ]
        result: dict[str, Any] = {
            "protocol": MITSUNAGA_PROXEMICS.name,
            "learner": name,
            "cohort": cohort,
            "patients": len(runs),
            "seed": seed,
            "minutes": minutes,
            "window_seconds": MITSUNAGA_PROXEMICS.window_seconds,
            "wall_seconds": round(time.perf_counter() - started, 3),
            "reward_mean": float(np.mean([np.mean(r.rewards) for r in runs])),
            "parameters": table_ii(runs),
            "adapted_at_least_part": adapted_at_least_part(runs),
        }
        if per_participant:
            result["per_patient"] = [
                {
                    "code": r.participant.code,
                    "preferred": r.participant.preferred,
                    "acceptable": {k: list(v) for k, v in r.participant.acceptable.items()},
                    "learned": r.learned(),
                }
                for r in runs
            ]
        results.append(result)
    return results


def format_table(results: list[dict[str, Any]]) -> str:
    head = results[0]
    lines = [
        f"protocol {head['protocol']}, cohort {head['cohort']}, {head['patients']} "
        f"participants, seed {head['seed']}, {head['minutes']:g} min sessions, "
        f"{head['window_seconds']:g} s behaviours",
        "",
        "deviation from the preferred value, epsilon units (Table II): initial -> learned "
        "(mean of the last quarter); in brackets the share within the acceptable interval",
        f"{'parameter':<20} {'paper':>14} " + " ".join(f"{r['learner']:>22}" for r in results),
    ]
    for name in SPACE.names:
        paper = PAPER[name]
        cells = []
        for r in results:
            p = r["parameters"][name]
            cells.append(
                f"{p['deviation_initial']:.1f} -> {p['deviation_learned']:.1f} "
                f"[{p['within_acceptable']:.0%}]"
            )
        lines.append(
            f"{name:<20} {paper['deviation_initial']:>5.1f} -> {paper['deviation_learned']:.1f}   "
            + " ".join(f"{c:>22}" for c in cells)
        )
    lines.append(
        f"{'adapted at least part':<20} {'11 of 12':>14} "
        + " ".join(f"{r['adapted_at_least_part']:>17} of {r['patients']:<2}" for r in results)
    )
    lines.append(
        f"{'wall seconds':<20} {'':>14} " + " ".join(f"{r['wall_seconds']:>22.1f}" for r in results)
    )
    return "\n".join(lines)


def bench_main(args: argparse.Namespace) -> int:
    """`attune bench adaptation --protocol mitsunaga-proxemics ...`; exit 2 on bad input."""
    if args.cohort_file:
        cohort, participants = load_cohort(args.cohort_file)
    elif args.cohort:
        raise AdaptationError(
            f"--cohort {args.cohort} is a cohort of exercising patients; mitsunaga-proxemics "
            "takes --cohort-file with participants (app/simulation/proxemics_cohorts/)"
        )
    else:
        cohort, participants = builtin_cohort()
    participants = participants[: args.patients]
    learners = list(DEFAULT_LEARNERS) if args.learner == "all" else [args.learner]
    results = run_bench(
        learners=learners,
        participants=participants,
        cohort=cohort,
        seed=args.seed,
        minutes=args.minutes,
        per_participant=args.per_patient,
    )
    if args.json:
        print(json.dumps(results if args.learner == "all" else results[0], indent=2))
    else:
        print(format_table(results))
    return 0


def format_run(run: ProxemicsRun) -> str:
    """One simulated session behaviour by behaviour, then learned against preferred."""
    p = run.participant
    lines = [
        f"protocol {MITSUNAGA_PROXEMICS.name}, learner {run.learner}, participant {p.code}"
        + ("" if p.responsive else " (does not respond)")
        + (", watches fast motions" if p.watches_fast_motion else ""),
        f"{'window':>6} {'behaviour':<20} {'distance':>14} {'gaze':>5} {'wait':>5} "
        f"{'speed':>5} {'moved mm':>9} {'gaze %':>7} {'reward':>7}",
    ]
    for w in run.windows:
        b = w["behaviour"]
        distance = w["interaction"]["distance_parameter"]
        lines.append(
            f"{w['index']:>6} {w['interaction']['key']:<20} "
            f"{distance.split('_')[0][:8]:>8} {b[distance]:>5.2f} {b['gaze_meeting_ratio']:>5.2f} "
            f"{b['waiting_time']:>5.2f} {b['motion_speed']:>5.2f} {w['movement_mm']:>9.0f} "
            f"{100 * (w['gaze_fraction'] or 0):>6.0f}% {w['reward']:>7.0f}"
        )
    learned = run.learned()
    lines.append("")
    lines.append("learned (mean of the last quarter) against preferred [acceptable]:")
    for parameter in SPACE.parameters:
        low, high = p.acceptable[parameter.name]
        lines.append(
            f"  {parameter.title:<20} {parameter.format(learned[parameter.name]):>8} "
            f"preferred {parameter.format(p.preferred[parameter.name]):>8} "
            f"[{parameter.format(low)}, {parameter.format(high)}]"
            + ("" if p.within(parameter.name, learned[parameter.name]) else "  outside")
        )
    return "\n".join(lines)


def simulate_local_main(args: argparse.Namespace) -> int:
    """`attune simulate local --protocol mitsunaga-proxemics`: one session, printed."""
    _, participants = load_cohort(args.cohort_file) if args.cohort_file else builtin_cohort()
    participant = participants[args.seed % len(participants)]
    run = run_proxemics_session(participant, args.learner, seed=args.seed, minutes=args.minutes)
    print(format_run(run))
    return 0

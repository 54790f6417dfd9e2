"""The adaptation benchmark: whole simulated sessions per learner, against the oracle."""

from __future__ import annotations

import argparse
import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.adaptation.engine import HOLDS
from app.adaptation.errors import AdaptationError
from app.adaptation.learners import LEARNERS, learner_class
from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.arguments import non_negative_int, positive_int
from app.simulation.cohorts import Cohort
from app.simulation.patient import SimulatedPatient
from app.simulation.session import SessionSettings, SimulatedSession, run_session

ORACLE = "oracle"
# Between a patient's sessions the fresh rate varies by this log-normal spread (a patient
# is slower or faster on another day); fatigue starts afresh each session.
RATE_SPREAD_BETWEEN_SESSIONS = 0.15


@dataclass(frozen=True)
class PatientSeeds:
    """Independent streams per simulated patient: who they are, their noise, the learner's."""

    patient: np.random.SeedSequence
    noise: np.random.SeedSequence
    learner: np.random.SeedSequence


def patient_seeds(seed: int, patients: int) -> list[PatientSeeds]:
    return [PatientSeeds(*child.spawn(3)) for child in np.random.SeedSequence(seed).spawn(patients)]


def simulate(
    protocol_name: str,
    learner: str,
    patient: SimulatedPatient,
    seeds: PatientSeeds,
    settings: SessionSettings,
    learner_options: dict[str, Any] | None = None,
) -> SimulatedSession:
    """One session; the same seeds give the same noise to every learner."""
    return run_session(
        get_protocol(protocol_name),
        patient,
        learner,
        settings=settings,
        learner_rng=generator(seeds.learner),
        noise_rng=generator(seeds.noise),
        learner_options=learner_options,
    )


@dataclass(frozen=True)
class Visit:
    """One of a patient's sessions: who they are that day, and that session's seeds."""

    patient: SimulatedPatient
    seeds: PatientSeeds


def _child(seed: np.random.SeedSequence, key: int) -> np.random.SeedSequence:
    # Derived without spawn(), which would move the parent on between learners.
    return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, key))


def patient_visits(
    cohort: Cohort, seeds: PatientSeeds, sessions: int, drift_after: int | None
) -> list[Visit]:
    """A patient's sessions in a row: stable preferences (unless they drift), a varying rate.

    The first visit is exactly today's one-session patient; with ``drift_after`` d the
    preferences are drawn afresh (same personality) for sessions d+1 onwards.
    """
    patient = cohort.sample(generator(seeds.patient))
    visits = [Visit(patient, seeds)]
    preferred = patient.preferred
    for k in range(1, sessions):
        rng = generator(_child(seeds.patient, k))
        if drift_after is not None and k == drift_after:
            for attempt in range(100):
                other = cohort.sample(generator(_child(seeds.patient, 1000 + attempt)))
                if other.personality == patient.personality and other.preferred != preferred:
                    preferred = other.preferred
                    break
        rate = patient.rate * float(np.exp(rng.normal(0.0, RATE_SPREAD_BETWEEN_SESSIONS)))
        day = dataclasses.replace(patient, rate=rate, preferred=preferred)
        day_seeds = PatientSeeds(seeds.patient, _child(seeds.noise, k), _child(seeds.learner, k))
        visits.append(Visit(day, day_seeds))
    return visits


def run_course(
    protocol: str,
    learner: str,
    visits: list[Visit],
    settings: SessionSettings,
    options: dict[str, Any] | None,
    first: dict[str, Any] | None = None,
) -> list[SimulatedSession]:
    """A patient's sessions in a row, each starting from what the one before learnt."""
    space = get_protocol(protocol).space(visits[0].patient.personality)
    carried = dict(first or {})
    course = []
    for visit in visits:
        session = simulate(
            protocol, learner, visit.patient, visit.seeds, settings, {**(options or {}), **carried}
        )
        course.append(session)
        carried = learner_class(learner).patient_options(space, session.learnt)
    return course


def population_first_options(
    protocol: str,
    learner: str,
    cohort: Cohort,
    seeds: list[PatientSeeds],
    settings: SessionSettings,
    options: dict[str, Any] | None,
) -> dict[str, dict[str, Any]]:
    """Per personality, the first-session options a population of finished sessions gives."""
    learnt: dict[str, list[dict[str, Any]]] = {}
    for s in seeds:
        patient = cohort.sample(generator(s.patient))
        session = simulate(protocol, learner, patient, s, settings, options)
        learnt.setdefault(patient.personality, []).append(session.learnt)
    prot = get_protocol(protocol)
    return {
        personality: learner_class(learner).population_options(prot.space(personality), others)
        for personality, others in learnt.items()
    }


def run_benchmark(
    *,
    protocol: str,
    learners: list[str],
    cohort: Cohort,
    patients: int,
    seed: int,
    settings: SessionSettings,
    learner_options: dict[str, dict[str, Any]] | None = None,
    per_patient: bool = False,
    sessions: int = 1,
    population: int = 0,
    drift_after: int | None = None,
) -> list[dict[str, Any]]:
    """Simulate ``patients`` courses of ``sessions`` per learner; one result per learner."""
    cohort.check_protocol(get_protocol(protocol))
    for name in learners:
        learner_class(name)
    for label, value, low in (("patients", patients, 1), ("sessions", sessions, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise AdaptationError(f"{label} must be a whole number >= {low}, not {value!r}")
    if isinstance(population, bool) or not isinstance(population, int) or population < 0:
        raise AdaptationError(f"population must be a whole number >= 0, not {population!r}")
    if drift_after is not None and sessions < 2:
        raise AdaptationError(
            "preferences drift between sessions: --drift-after needs --sessions 2 or more"
        )
    if drift_after is not None and not 1 <= drift_after < sessions:
        raise AdaptationError(
            f"--drift-after {drift_after} must be below --sessions {sessions} (1 .. {sessions - 1})"
        )
    options = learner_options or {}
    # The population's patients are the next children of the same seed: the measured
    # patients are the same with or without a population.
    all_seeds = patient_seeds(seed, patients + population)
    seeds, others = all_seeds[:patients], all_seeds[patients:]
    courses = [patient_visits(cohort, s, sessions, drift_after) for s in seeds]
    oracle_started = time.perf_counter()
    oracle = [
        [simulate(protocol, ORACLE, v.patient, v.seeds, settings) for v in visits]
        for visits in courses
    ]
    oracle_seconds = time.perf_counter() - oracle_started
    results = []
    for name in learners:
        started = time.perf_counter()
        if name == ORACLE:
            runs = oracle
        else:
            firsts = (
                population_first_options(
                    protocol, name, cohort, others, settings, options.get(name)
                )
                if population
                else {}
            )
            runs = [
                run_course(
                    protocol,
                    name,
                    visits,
                    settings,
                    options.get(name),
                    firsts.get(visits[0].patient.personality),
                )
                for visits in courses
            ]
        wall = time.perf_counter() - started + (oracle_seconds if name != ORACLE else 0.0)
        result = summarise(
            protocol,
            name,
            cohort.name,
            seed,
            settings,
            [r[0] for r in runs],
            [o[0] for o in oracle],
            wall,
            per_patient,
        )
        if sessions > 1 or population:
            by_session = [
                summarise(
                    protocol,
                    name,
                    cohort.name,
                    seed,
                    settings,
                    [r[k] for r in runs],
                    [o[k] for o in oracle],
                    wall,
                    False,
                )
                for k in range(sessions)
            ]
            result["sessions"] = sessions
            result["population"] = population
            result["drift_after"] = drift_after
            result["efficiency_by_session"] = [b["efficiency"] for b in by_session]
            result["final_match_rate_by_session"] = [b["final_match_rate"] for b in by_session]
        results.append(result)
    return results


def summarise(
    protocol: str,
    learner: str,
    cohort: str,
    seed: int,
    settings: SessionSettings,
    sessions: list[SimulatedSession],
    oracle: list[SimulatedSession],
    wall_seconds: float,
    per_patient: bool,
) -> dict[str, Any]:
    names = sessions[0].space.names
    efficiency = [
        s.exercises / o.exercises if o.exercises else 1.0
        for s, o in zip(sessions, oracle, strict=True)
    ]
    result: dict[str, Any] = {
        "protocol": protocol,
        "learner": learner,
        "cohort": cohort,
        "patients": len(sessions),
        "seed": seed,
        "minutes": settings.minutes,
        "window_seconds": settings.window_seconds,
        "gate": settings.gate_mode,
        "wall_seconds": round(wall_seconds, 3),
        "final_match_rate": {
            n: float(np.mean([s.final_matches()[n] for s in sessions])) for n in names
        },
        "time_in_preferred": {
            n: float(np.mean([s.time_in_preferred()[n] for s in sessions])) for n in names
        },
        "efficiency": float(np.mean(efficiency)),
        "exercises_mean": float(np.mean([s.exercises for s in sessions])),
        "oracle_exercises_mean": float(np.mean([o.exercises for o in oracle])),
        "mostly_preferred": mostly_preferred(sessions),
    }
    if per_patient:
        result["per_patient"] = [patient_row(i, s) for i, s in enumerate(sessions, start=1)]
    return result


def mostly_preferred(sessions: list[SimulatedSession]) -> dict[str, int]:
    """Per parameter, how many patients spent more time at their preferred level than any other."""
    counts = {}
    for index, name in enumerate(sessions[0].space.names):
        hits = 0
        for s in sessions:
            at = s.seconds_at_level()[name]
            preferred = at.get(s.preferred[index], 0.0)
            if all(preferred > t for level, t in at.items() if level != s.preferred[index]):
                hits += 1
        counts[name] = hits
    return counts


def patient_row(number: int, session: SimulatedSession) -> dict[str, Any]:
    """One patient's share of time per level of every parameter, and their preference."""
    shares = {
        name: {str(level): share for level, share in levels.items()}
        for name, levels in session.shares_at_level().items()
    }
    return {
        "patient": number,
        "personality": session.patient.personality,
        "preferred": session.space.as_dict(session.preferred),
        "final": session.space.as_dict(session.final),
        "share_at_level": shares,
        "exercises": session.exercises,
    }


def format_table(results: list[dict[str, Any]]) -> str:
    """A plain-text comparison, one row per learner."""
    names = list(results[0]["time_in_preferred"])
    head = results[0]
    w = max(10, *(len(r["learner"]) for r in results))  # the learner column fits every name
    lines = [
        f"protocol {head['protocol']}, cohort {head['cohort']}, {head['patients']} patients, "
        f"seed {head['seed']}, {head['minutes']:g} min sessions, "
        f"{head['window_seconds']:g} s windows, gate {head['gate']}",
        "",
        f"{'learner':<{w}} {'efficiency':>10} "
        + " ".join(f"{'final ' + n:>14}" for n in names)
        + " "
        + " ".join(f"{'time ' + n:>14}" for n in names)
        + f" {'wall s':>8}",
    ]
    for r in results:
        lines.append(
            f"{r['learner']:<{w}} {r['efficiency']:>10.3f} "
            + " ".join(f"{r['final_match_rate'][n]:>14.2f}" for n in names)
            + " "
            + " ".join(f"{r['time_in_preferred'][n]:>14.2f}" for n in names)
            + f" {r['wall_seconds']:>8.2f}"
        )
    lines.append("")
    lines.append(
        "efficiency: exercises / the oracle's for the same patient and seed; final: share of "
        "patients who end at their preferred level; time: mean share of the session there"
    )
    if "efficiency_by_session" in head:
        lines[0] += (
            f", {head['sessions']} sessions per patient"
            + (
                f", a population prior from {head['population']} patients"
                if head["population"]
                else ""
            )
            + (
                f", preferences drift after session {head['drift_after']}"
                if head["drift_after"]
                else ""
            )
        )
        lines.append("")
        lines.append(f"{'learner':<{w}} efficiency by session (the row above is session 1)")
        for r in results:
            lines.append(
                f"{r['learner']:<{w}} " + " ".join(f"{e:>6.3f}" for e in r["efficiency_by_session"])
            )
    return "\n".join(lines)


def format_per_patient(result: dict[str, Any]) -> str:
    """Tapus Fig. 6 as text: per patient, % of time at each level, the preference starred."""
    lines = [f"learner {result['learner']}: % of session time per level (* = preferred)"]
    for name in result["time_in_preferred"]:
        lines.append("")
        lines.append(f"{name}:")
        for row in result["per_patient"]:
            cells = []
            for level, share in row["share_at_level"][name].items():
                star = "*" if float(level) == float(row["preferred"][name]) else " "
                cells.append(f"Id={level}{star}{share * 100:5.1f}%")
            lines.append(f"  P{row['patient']:<3} {row['personality']:<9} " + "  ".join(cells))
        lines.append(
            f"  preferred level had the most time for {result['mostly_preferred'][name]}"
            f" of {result['patients']} patients"
        )
    return "\n".join(lines)


# One session per patient, no population prior, no drift: what a run without the options does.
COURSE_DEFAULTS = {"sessions": 1, "population": 0, "drift_after": None}


def add_course_options(parser: argparse.ArgumentParser) -> None:
    """The options that run each simulated patient through several sessions."""
    parser.add_argument(
        "--sessions",
        type=positive_int,
        default=COURSE_DEFAULTS["sessions"],
        help="sessions per patient in a row, each starting from the last (default 1)",
    )
    parser.add_argument(
        "--population",
        type=non_negative_int,
        default=COURSE_DEFAULTS["population"],
        metavar="N",
        help="first run N other patients whose finished sessions give a population prior",
    )
    parser.add_argument(
        "--drift-after",
        type=positive_int,
        metavar="S",
        help="the patients' preferences change after session S",
    )


def course_arguments(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "sessions": args.sessions,
        "population": args.population,
        "drift_after": args.drift_after,
    }


PAPER_PATIENTS = 11  # Tapus 2008's pilot participants


def paper_check(
    *,
    protocol: str,
    learner: str,
    cohort: Cohort,
    seeds: int,
    first_seed: int,
    settings: SessionSettings,
) -> dict[str, Any]:
    """Tapus Fig. 6 over many seeds: how often the preferred style has the most time for
    at least 10 of 11 patients (the paper's count), instead of one seed's count."""
    counts = []
    for seed in range(first_seed, first_seed + seeds):
        result = run_benchmark(
            protocol=protocol,
            learners=[learner],
            cohort=cohort,
            patients=PAPER_PATIENTS,
            seed=seed,
            settings=settings,
        )[0]
        counts.append(result["mostly_preferred"][result_parameter(result)])
    return {
        "protocol": protocol,
        "learner": learner,
        "cohort": cohort.name,
        "seeds": seeds,
        "first_seed": first_seed,
        "gate": settings.gate_mode,
        "hold": settings.hold,
        "counts": {str(k): counts.count(k) for k in range(PAPER_PATIENTS + 1) if k in counts},
        "probability_10_of_11": sum(c >= 10 for c in counts) / seeds,
        "mean_count": float(np.mean(counts)),
    }


def result_parameter(result: dict[str, Any]) -> str:
    """The parameter Fig. 6 is about: the style (exp1) or the voice (exp2), the first one."""
    return next(iter(result["mostly_preferred"]))


def cmd_paper_check(args: argparse.Namespace) -> int:
    from app.cli.session_options import cohort_from, session_settings

    settings = dataclasses.replace(session_settings(args), hold=args.hold)
    result = paper_check(
        protocol=args.protocol,
        learner=args.learner,
        cohort=cohort_from(args),
        seeds=args.seeds,
        first_seed=args.seed,
        settings=settings,
    )
    print(
        f"{result['learner']} (gate {result['gate']}, holding the {result['hold']}), "
        f"{result['cohort']}, {args.seeds} seeds of {PAPER_PATIENTS} patients from seed "
        f"{args.seed}: the preferred level had the most time for >= 10 of 11 patients in "
        f"{result['probability_10_of_11']:.0%} of them (mean {result['mean_count']:.1f} of 11; "
        "Tapus 2008 Fig. 6: 10 of 11)"
    )
    print("patients per seed: " + ", ".join(f"{k}: {n}" for k, n in result["counts"].items()))
    return 0


def add_paper_check(benches: Any, add_session_options: Any) -> None:
    """`attune bench paper-check`: Tapus Fig. 6 as a probability over seeds."""
    check = benches.add_parser(
        "paper-check", help="how often a learner reproduces Tapus Fig. 6 (10 of 11), over seeds"
    )
    add_session_options(check)
    # The oracle runs each patient's preference from the start: nothing to check there.
    learners = [n for n, cls in LEARNERS.items() if n != ORACLE and "ordinal" in cls.supports]
    check.add_argument("--learner", default="pgrl", choices=learners)
    check.add_argument("--seeds", type=positive_int, default=100, help="seeds to run (default 100)")
    check.add_argument(
        "--hold",
        choices=HOLDS,
        default="last",
        help="while the gate holds, run the last window's behaviour or the learner's policy",
    )
    check.set_defaults(run=cmd_paper_check)

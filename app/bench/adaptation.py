"""The adaptation benchmark: whole simulated sessions per learner, against the oracle."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.learners import learner_class
from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.simulation.cohorts import Cohort
from app.simulation.patient import SimulatedPatient
from app.simulation.session import SessionSettings, SimulatedSession, run_session

ORACLE = "oracle"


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
) -> list[dict[str, Any]]:
    """Simulate ``patients`` sessions per learner; one result object per learner."""
    cohort.check_protocol(get_protocol(protocol))
    for name in learners:
        learner_class(name)
    if isinstance(patients, bool) or not isinstance(patients, int) or patients < 1:
        raise AdaptationError(f"patients must be a whole number >= 1, not {patients!r}")
    options = learner_options or {}
    seeds = patient_seeds(seed, patients)
    cohort_patients = [cohort.sample(generator(s.patient)) for s in seeds]
    oracle_started = time.perf_counter()
    oracle = [
        simulate(protocol, ORACLE, p, s, settings)
        for p, s in zip(cohort_patients, seeds, strict=True)
    ]
    oracle_seconds = time.perf_counter() - oracle_started
    results = []
    for name in learners:
        started = time.perf_counter()
        sessions = (
            oracle
            if name == ORACLE
            else [
                simulate(protocol, name, p, s, settings, options.get(name))
                for p, s in zip(cohort_patients, seeds, strict=True)
            ]
        )
        wall = time.perf_counter() - started + (oracle_seconds if name != ORACLE else 0.0)
        results.append(
            summarise(
                protocol, name, cohort.name, seed, settings, sessions, oracle, wall, per_patient
            )
        )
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
    lines = [
        f"protocol {head['protocol']}, cohort {head['cohort']}, {head['patients']} patients, "
        f"seed {head['seed']}, {head['minutes']:g} min sessions, "
        f"{head['window_seconds']:g} s windows, gate {head['gate']}",
        "",
        f"{'learner':<10} {'efficiency':>10} "
        + " ".join(f"{'final ' + n:>14}" for n in names)
        + " "
        + " ".join(f"{'time ' + n:>14}" for n in names)
        + f" {'wall s':>8}",
    ]
    for r in results:
        lines.append(
            f"{r['learner']:<10} {r['efficiency']:>10.3f} "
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

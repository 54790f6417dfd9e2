"""A whole mitsunaga-proxemics session with a simulated participant, through the real
session machine and pose scoring (no server): what the benchmark and the demo run."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np

from app.adaptation.gate import Gate
from app.adaptation.mitsunaga import (
    BEHAVIOUR_SECONDS,
    MITSUNAGA_PROXEMICS,
    SESSION_MINUTES,
    SPACE,
    interaction_at,
    learned_values,
)
from app.adaptation.pose import check, downsample
from app.adaptation.rng import generator
from app.sessions.machine import SessionMachine
from app.simulation.proxemics_participant import Participant, Reaction, react

START = datetime(2025, 3, 3, 9, 0, tzinfo=UTC)


@dataclass(frozen=True)
class ProxemicsRun:
    """What a simulated session did: the robot's behaviours, the learner's best, rewards."""

    participant: Participant
    learner: str
    seconds: float
    behaviours: list[tuple[float, dict[str, float]]]  # (session seconds, behaviour run)
    learned_trace: list[tuple[float, dict[str, float]]]  # (session seconds, learner's best)
    rewards: list[float]
    windows: list[dict[str, Any]]  # each closed window's log entry, with its behaviour
    machine: SessionMachine

    def learned(self) -> dict[str, float]:
        """Mean of the learner's best over the last quarter (Table II)."""
        return learned_values(self.learned_trace, self.seconds)

    def deviation(self, values: dict[str, float]) -> dict[str, float]:
        """Distance of ``values`` from the participant's preference, in epsilon units."""
        return {
            p.name: abs(values[p.name] - self.participant.preferred[p.name]) / p.step
            for p in SPACE.parameters
        }


def frames_of(reaction: Reaction, hz: float) -> list[list[float]]:
    """The behaviour's capture at ``hz``, checked and downsampled as the server does."""
    samples = reaction.frames(hz)
    return [p.to_point() for p in downsample(check(samples, None).accepted, None)]


def run_proxemics_session(
    participant: Participant,
    learner: str,
    *,
    seed: int,
    minutes: float = SESSION_MINUTES,
    hz: float = 5.0,
    learner_options: dict[str, Any] | None = None,
) -> ProxemicsRun:
    """One session: the machine picks each behaviour, the participant reacts, poses score it.

    ``hz`` is the capture rate simulated: 60 as the real device, 5 (the default) gives the
    same 5 Hz points the server keeps, faster.
    """
    options = {**MITSUNAGA_PROXEMICS.learner_defaults.get(learner, {}), **(learner_options or {})}
    machine = SessionMachine.create(
        protocol=MITSUNAGA_PROXEMICS.name,
        personality="introvert",
        learner=learner,
        seed=seed,
        window_seconds=BEHAVIOUR_SECONDS,
        session_minutes=minutes,
        gate=Gate(mode="off"),
        learner_options=options,
    )
    rng = generator(np.random.SeedSequence([seed, 2008]))
    t0 = START.timestamp()
    machine.start(START)
    position, robot = (0.0, 0.0), None
    behaviours, trace, rewards, windows = [], [], [], []
    index = 0
    while machine.status == "running":
        start = index * BEHAVIOUR_SECONDS
        behaviour = SPACE.as_dict(machine.engine.behaviour)
        behaviours.append((start, behaviour))
        reaction = react(
            participant,
            behaviour,
            interaction_at(seed, index),
            start=t0 + start,
            seconds=BEHAVIOUR_SECONDS,
            position=position,
            robot_from=robot,
            rng=rng,
        )
        points = frames_of(reaction, hz)
        entries = []
        if points:
            entries += machine.pose(datetime.fromtimestamp(points[-1][0], UTC), {"points": points})
        entries += machine.tick(
            datetime.fromtimestamp(t0 + start + BEHAVIOUR_SECONDS, UTC), source="client"
        )
        for entry in entries:
            if entry.type == "window_closed":
                rewards.append(entry.data["reward"])
                interaction = interaction_at(seed, entry.data["index"]).to_json()
                windows.append({**entry.data, "interaction": interaction})
        trace.append((start, SPACE.as_dict(machine.engine.learner.best())))
        position, robot = reaction.end_position, reaction.robot_x
        index += 1
    return ProxemicsRun(
        participant=participant,
        learner=learner,
        seconds=machine.session_seconds,
        behaviours=behaviours,
        learned_trace=trace,
        rewards=rewards,
        windows=windows,
        machine=machine,
    )

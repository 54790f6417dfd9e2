"""A simulated participant of Mitsunaga 2008's study: body signals from comfort, as poses.

Each subject has a preferred value and an acceptable interval per parameter (as measured in
Sec. III-C-4/5, Fig. 4-5). During one interaction behaviour their discomfort with each
parameter the behaviour uses is

    u = tanh(max(0, |v - p| - slack) / width)

in epsilon units: nothing within a slack around the preference, rising outside it, and
flat far from it (Sec. V: "the behaviors of the subject did not display any difference ...
if the current parameter was too far from the preferred values"). Discomfort shows as:

- too close (distance below the preference): stepping back, more so when the robot also
  meets the gaze much (distance x gaze, Sec. I after [3]); too far: a small step closer;
- stared at too long (gaze-meeting ratio above the preference): averting the gaze; too
  little: a little less gaze;
- waiting too long or too short: looking away, fidgeting;
- motions too fast: watching the arms rather than the face (or, for a "watcher" like
  subject 3, fixing the gaze on the robot: Sec. IV-4), stepping back a little;

on top of the subject's own sway and glances (noise). Non-responders (3 of 15, Sec. IV)
neither step nor avert the gaze. The person's trajectory is a function of time, so the
same behaviour can be sampled at 60 Hz (the real pipeline) or at 5 Hz (the benchmark).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.mitsunaga import BY_KEY, SPACE, Interaction, active_parameters
from app.adaptation.pose import SAMPLE_HZ, Pose, Sample
from app.adaptation.space import Space

NAMES = SPACE.names
DISTANCES = ("intimate_distance", "personal_distance", "social_distance")


@dataclass(frozen=True)
class Participant:
    """One subject: preferences, acceptable intervals, how strongly and how they react."""

    code: str
    preferred: dict[str, float]
    acceptable: dict[str, tuple[float, float]]
    responsive: bool = True  # False: a non-responder, who shows nothing (Sec. IV)
    watches_fast_motion: bool = False  # subject 3: gazes at fast motions (Sec. IV-4)
    step_back_mm: float = 260.0  # full discomfort at a too-close distance: mm stepped back
    gaze_aversion: float = 0.45  # full discomfort at being stared at: gaze share lost
    baseline_gaze: float = 0.8  # share of a comfortable behaviour spent looking at the robot
    sway_mm: float = 4.0  # amplitude of standing sway
    glance_rate: float = 0.15  # glances away per second in a comfortable behaviour

    def __post_init__(self) -> None:
        for name in NAMES:
            if name not in self.preferred or name not in self.acceptable:
                raise AdaptationError(f"participant {self.code}: no preference for {name}")
            low, high = self.acceptable[name]
            if not low <= self.preferred[name] <= high:
                raise AdaptationError(
                    f"participant {self.code}: preferred {name} {self.preferred[name]} is "
                    f"outside their acceptable interval [{low}, {high}]"
                )

    def within(self, name: str, value: float) -> bool:
        low, high = self.acceptable[name]
        return low <= value <= high

    def discomfort(self, space: Space, name: str, value: float) -> float:
        """0 (comfortable) to 1, signed: negative below the preference, positive above."""
        p = space[name]
        off = (value - self.preferred[name]) / p.step
        low, high = self.acceptable[name]
        # The slack is half the acceptable interval on that side (at least a quarter step).
        slack = max(0.25, 0.5 * abs((low if off < 0 else high) - self.preferred[name]) / p.step)
        beyond = max(0.0, abs(off) - slack)
        return math.copysign(math.tanh(beyond / 1.5), off)

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["acceptable"] = {k: list(v) for k, v in self.acceptable.items()}
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Participant:
        if not isinstance(data, dict):
            raise AdaptationError(f"a participant is a JSON object, not {data!r}")
        try:
            fields = dict(data)
            fields["acceptable"] = {
                k: (float(a), float(b)) for k, (a, b) in data["acceptable"].items()
            }
            fields["preferred"] = {k: float(v) for k, v in data["preferred"].items()}
            return cls(**fields)
        except KeyError as exc:
            raise AdaptationError(f"missing field {exc}") from None
        except (AttributeError, TypeError, ValueError) as exc:
            raise AdaptationError(str(exc)) from None


@dataclass(frozen=True)
class Reaction:
    """How the person moves and looks during one behaviour: a function of time."""

    start: float  # session epoch seconds
    seconds: float
    origin: tuple[float, float]  # where the person stands at the start, mm
    step_mm: float  # signed: + away from the robot
    step_at: float  # seconds into the behaviour the step happens
    robot_x: float  # where the robot stands for the behaviour (the person on the x axis)
    robot_from: float  # where it stood before: it drives there in the first second
    looks: list[tuple[float, float]] = field(default_factory=list)  # (from, to) seconds
    sway: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # amp x, amp y, fx, fy

    def sample(self, t: float) -> Sample:
        """The person's and the robot's pose at session time ``t`` (epoch seconds)."""
        s = t - self.start
        # A smooth step over 1 s (a person steps, they do not teleport).
        moved = self.step_mm * min(1.0, max(0.0, s - self.step_at))
        ax, ay, fx, fy = self.sway
        x = self.origin[0] - moved + ax * math.sin(2 * math.pi * fx * s)
        y = self.origin[1] + ay * math.sin(2 * math.pi * fy * s + 1.0)
        robot = self.robot_from + (self.robot_x - self.robot_from) * min(1.0, max(0.0, s))
        toward = math.atan2(0.0 - y, robot - x)
        looking = any(a <= s < b for a, b in self.looks)
        heading = toward if looking else toward + (0.9 if int(s * 7) % 2 else -0.9)
        return Sample(t, Pose(x, y, heading), Pose(robot, 0.0, math.pi))

    def frames(self, hz: float) -> list[Sample]:
        count = round(self.seconds * hz)
        return [self.sample(self.start + k / hz) for k in range(count)]

    @property
    def end_position(self) -> tuple[float, float]:
        return (self.origin[0] - self.step_mm, self.origin[1])


def _looking_spans(
    share: float, seconds: float, rng: np.random.Generator
) -> list[tuple[float, float]]:
    """Spans of looking at the robot adding up to ``share`` of the behaviour, in pieces."""
    share = min(1.0, max(0.0, share))
    pieces = max(1, int(rng.integers(1, 4)))
    away = (1.0 - share) * seconds
    gaps = rng.dirichlet(np.ones(pieces)) * away if away > 0 else np.zeros(pieces)
    looks = rng.dirichlet(np.ones(pieces)) * share * seconds
    spans, t = [], 0.0
    for look, gap in zip(looks, gaps, strict=True):
        spans.append((t, t + float(look)))
        t += float(look) + float(gap)
    return spans


def react(
    participant: Participant,
    behaviour: dict[str, float],
    interaction: Interaction,
    *,
    start: float,
    seconds: float,
    position: tuple[float, float],
    robot_from: float | None,
    rng: np.random.Generator,
) -> Reaction:
    """The person's reaction to one behaviour run with ``behaviour``'s parameters."""
    active = active_parameters(interaction)
    u = {n: participant.discomfort(SPACE, n, behaviour[n]) if n in active else 0.0 for n in NAMES}
    distance = interaction.distance_parameter
    gaze_ratio = behaviour["gaze_meeting_ratio"]
    step = 0.0
    gaze = participant.baseline_gaze
    if participant.responsive:
        close = max(0.0, -u[distance])
        far = max(0.0, u[distance])
        # Being stared at while close is worse; averted gaze lessens it (Sec. I, after [3]).
        step += participant.step_back_mm * close * (0.6 + 0.6 * gaze_ratio)
        step -= 0.3 * participant.step_back_mm * far
        if interaction.human_moves and interaction.distance_class != "social":
            # A hug, a touch or a handshake from too far: the person walks up to reach.
            excess = behaviour[distance] - participant.acceptable[distance][1]
            step -= 0.8 * 1000.0 * max(0.0, excess)
        gaze -= 0.15 * close
        stared, ignored = max(0.0, u["gaze_meeting_ratio"]), max(0.0, -u["gaze_meeting_ratio"])
        gaze -= participant.gaze_aversion * stared + 0.15 * ignored
        gaze -= 0.2 * abs(u["waiting_time"])
        step += 40.0 * abs(u["waiting_time"])
        fast, slow = max(0.0, u["motion_speed"]), max(0.0, -u["motion_speed"])
        if participant.watches_fast_motion:
            gaze += 0.25 * fast  # fixes the gaze on the robot: the reward likes it faster
        else:
            gaze -= 0.3 * fast
            step += 60.0 * fast
        gaze -= 0.1 * slow
    # Noise: the subject's own glances and sway, and a step now and then for no reason.
    gaze += float(rng.normal(0.0, 0.05)) - participant.glance_rate * float(rng.exponential(0.3))
    step += float(rng.normal(0.0, 25.0))
    sway = (
        participant.sway_mm * float(rng.uniform(0.5, 1.5)),
        participant.sway_mm * float(rng.uniform(0.5, 1.5)),
        float(rng.uniform(0.2, 0.6)),
        float(rng.uniform(0.2, 0.6)),
    )
    robot_x = position[0] + behaviour[distance] * 1000.0
    return Reaction(
        start=start,
        seconds=seconds,
        origin=position,
        step_mm=step,
        step_at=float(rng.uniform(1.0, 3.0)),
        robot_x=robot_x,
        robot_from=robot_x if robot_from is None else robot_from,
        looks=_looking_spans(gaze, seconds, rng),
        sway=sway,
    )


# --- a cohort like the paper's: 12 subjects ------------------------------------------------

# Population of preferences: centred so that Table I's initial values lie the Table II
# initial deviations away on average (1.8, 1.6, 1.2, 2.4, 1.5, 1.4 epsilon), tolerances as
# Sec. IV reports (personal about 3 epsilon wide, social about 5).
POPULATION = {
    # name: (mean preferred, sd, tolerance below, tolerance above), physical units
    "intimate_distance": (0.27, 0.07, 0.10, 0.15),
    "personal_distance": (0.60, 0.14, 0.18, 0.27),
    "social_distance": (1.08, 0.22, 0.30, 0.45),
    "gaze_meeting_ratio": (0.50, 0.16, 0.10, 0.10),
    "waiting_time": (0.55, 0.30, 0.25, 0.30),
    "motion_speed": (0.98, 0.17, 0.10, 0.10),
}


def sample_participant(
    code: str, rng: np.random.Generator, *, responsive: bool = True
) -> Participant:
    """A subject drawn from POPULATION, inside the parameters' bounds."""
    preferred, acceptable = {}, {}
    for name, (mean, sd, below, above) in POPULATION.items():
        p = SPACE[name]
        value = float(np.clip(rng.normal(mean, sd), p.low + 0.02, p.high - 0.02))
        value = round(value, 2)
        low = round(max(p.low, value - below * float(rng.uniform(0.6, 1.4))), 2)
        high = round(min(p.high, value + above * float(rng.uniform(0.6, 1.4))), 2)
        preferred[name], acceptable[name] = value, (low, high)
    return Participant(code=code, preferred=preferred, acceptable=acceptable, responsive=responsive)


def mitsunaga_cohort(seed: int = 2008) -> list[Participant]:
    """Twelve subjects like the paper's: one a fast-motion watcher (subject 3), all respond."""
    rng = np.random.Generator(np.random.PCG64(seed))
    cohort = [sample_participant(f"S{k:02d}", rng) for k in range(1, 13)]
    third = cohort[2]
    cohort[2] = Participant(**{**asdict(third), "watches_fast_motion": True})
    return cohort


COHORTS = Path(__file__).with_name("proxemics_cohorts")


def cohort_to_json(name: str, participants: list[Participant]) -> dict[str, Any]:
    return {"name": name, "participants": [p.to_json() for p in participants]}


def cohort_from_json(data: Any, source: str) -> tuple[str, list[Participant]]:
    """A cohort file: {"name": ..., "participants": [Participant.to_json(), ...]}."""
    if not isinstance(data, dict) or not isinstance(data.get("participants"), list):
        raise AdaptationError(f"{source}: a cohort file holds a name and a list 'participants'")
    participants = []
    for number, item in enumerate(data["participants"], 1):
        try:
            participants.append(Participant.from_json(item))
        except AdaptationError as exc:
            raise AdaptationError(f"{source}: participant {number}: {exc}") from None
    if not participants:
        raise AdaptationError(f"{source}: the cohort has no participants")
    return str(data.get("name") or Path(source).stem), participants


def load_cohort(path: str | Path) -> tuple[str, list[Participant]]:
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise AdaptationError(f"cannot read cohort file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise AdaptationError(f"cannot read cohort file {path}: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise AdaptationError(f"cohort file {path} is not JSON: {exc}") from None
    return cohort_from_json(data, str(path))


def builtin_cohort() -> tuple[str, list[Participant]]:
    """The 12 subjects of app/simulation/proxemics_cohorts/mitsunaga2008.json."""
    return load_cohort(COHORTS / "mitsunaga2008.json")


class Performer:
    """One participant through a whole session, behaviour after behaviour: where they stand
    and where the robot stood carry on from one behaviour to the next."""

    def __init__(self, participant: Participant, rng: np.random.Generator) -> None:
        self.participant = participant
        self.rng = rng
        self.position: tuple[float, float] = (0.0, 0.0)
        self.robot: float | None = None

    def frames(
        self,
        behaviour: dict[str, float],
        interaction: str,
        start: float,
        seconds: float,
        hz: float = SAMPLE_HZ,
    ) -> list[Sample]:
        """The person's and the robot's poses at ``hz`` while the robot runs ``interaction``
        (a key of Fig. 3(b)) with ``behaviour``'s parameters, from epoch second ``start``."""
        reaction = react(
            self.participant,
            behaviour,
            BY_KEY[interaction],
            start=start,
            seconds=seconds,
            position=self.position,
            robot_from=self.robot,
            rng=self.rng,
        )
        self.position, self.robot = reaction.end_position, reaction.robot_x
        return reaction.frames(hz)

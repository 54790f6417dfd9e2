"""Proxemics and gaze (Mitsunaga et al. 2008): six continuous parameters, ten behaviours.

Mitsunaga, Smith, Kanda, Ishiguro & Hagita 2008, "Adapting robot behavior for human-robot
interaction", IEEE Trans. Robotics 24(4). The robot (Robovie II) runs one of ten
interaction behaviours at a time (Fig. 3(b)); each behaviour is one trial of a policy, and
PGRL (Fig. 2) updates the policy after T = 10 trials. The reward is read from motion
capture (app/adaptation/pose.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from app.adaptation.errors import AdaptationError
from app.adaptation.protocol import ALL_LEVELS, Protocol
from app.adaptation.rng import generator
from app.adaptation.space import ContinuousParameter, Space

MITSUNAGA = (
    "Mitsunaga, Smith, Kanda, Ishiguro & Hagita 2008, Adapting robot behavior for "
    "human-robot interaction, IEEE Trans. Robotics 24(4)"
)

# Hall's proxemic zones (Mitsunaga 2008, Sec. III-B), metres.
HALL_ZONES = {"intimate": (0.0, 0.45), "personal": (0.45, 1.2), "social": (1.2, 3.6)}

# Table I: initial values and step sizes; the bounds are Attune's (docs/mitsunaga.md says why).
PARAMETERS = (
    # Below 0.20 m the foreheads of Robovie II (1.2 m tall) and an adult standing would
    # touch; above 1.10 m a hug or a touch cannot be reached. The paper starts at 0.50 m,
    # outside Hall's intimate zone (Table I, footnote): kept.
    ContinuousParameter("intimate_distance", "Intimate distance", 0.20, 1.10, 0.15, 0.50, "m"),
    # Hall's personal zone 0.45-1.2 m with a step's margin below and two above: the
    # subjects' acceptable intervals (Fig. 4) reach past 1.2 m for handshakes.
    ContinuousParameter("personal_distance", "Personal distance", 0.35, 1.55, 0.15, 0.80, "m"),
    # From 0.55 m (closer is personal) to 2.35 m: the capture area was 3.5 m x 4.5 m with
    # the robot in the middle, so farther leaves the person no room to step back.
    ContinuousParameter("social_distance", "Social distance", 0.55, 2.35, 0.15, 1.00, "m"),
    # The share of each gaze cycle spent meeting the person's gaze: a fraction by nature.
    ContinuousParameter("gaze_meeting_ratio", "Gaze-meeting ratio", 0.0, 1.0, 0.1, 0.7),
    # No wait to 1.8 s: the stated preferences (Fig. 5) lie well inside; a longer pause
    # between "please hug me" and the gesture reads as the robot having stalled.
    ContinuousParameter("waiting_time", "Waiting time", 0.0, 1.8, 0.3, 0.17, "s"),
    # Half to 1.6 times the designed gesture speed: Robovie II's arms are not driven
    # faster, and slower than half a gesture no longer reads as one.
    ContinuousParameter("motion_speed", "Motion speed", 0.5, 1.6, 0.1, 1.0),
)
SPACE = Space(PARAMETERS)

DISTANCE_PARAMETER = {
    "intimate": "intimate_distance",
    "personal": "personal_distance",
    "social": "social_distance",
}


@dataclass(frozen=True)
class Interaction:
    """One of the robot's interaction behaviours (Fig. 3(b)) and the lines it says."""

    key: str
    title: str
    distance_class: str  # intimate, personal or social: which distance is active
    human_moves: bool  # (a)-(g) ask the person to act: waiting time applies (Sec. III-B)
    lines: tuple[str, ...]

    @property
    def distance_parameter(self) -> str:
        return DISTANCE_PARAMETER[self.distance_class]

    def to_json(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "title": self.title,
            "distance_class": self.distance_class,
            "distance_parameter": self.distance_parameter,
            "human_moves": self.human_moves,
            "lines": list(self.lines),
        }


# Fig. 3(b) of the journal paper; its letters give the order and (a)-(g) the behaviours that
# wait for the person. The distance classes are those of the conference version's Table I
# (Mitsunaga 2005), which the journal's figure marks I/P/S and its text confirms: (h) and (i)
# were moved to personal by the prestudy (footnote 2); the preference measurement used hug,
# handshake and monologue as the intimate, personal and social representatives.
INTERACTIONS = (
    Interaction("hug", "Ask to hug it", "intimate", True, ("Please hug me!",)),
    Interaction("ask_for_touch", "Ask to touch it", "personal", True, ("Touch me, please.",)),
    Interaction("handshake", "Ask for a handshake", "personal", True, ("Let's shake hands!",)),
    Interaction(
        "rock_paper_scissors",
        "Rock-paper-scissors",
        "social",
        True,
        ("Let's play rock-paper-scissors!", "Rock, paper, scissors!"),
    ),
    Interaction(
        "exercise", "Exercise", "social", True, ("Let's do some exercise. Swing your arms!",)
    ),
    Interaction(
        "pointing_game", "Pointing game", "social", True, ("Look where I point! Over there!",)
    ),
    Interaction("monologue", "Monologue", "social", True, ("Thank you. Bye-bye. See you again.",)),
    Interaction(
        "ask_where_from",
        "Ask where the person comes from",
        "personal",
        False,
        ("Where are you from?",),
    ),
    Interaction("ask_if_cute", "Ask if it is cute", "personal", False, ("Am I cute?",)),
    Interaction("just_looking", "Just look at the person", "social", False, ()),
)
BY_KEY = {i.key: i for i in INTERACTIONS}

BEHAVIOUR_SECONDS = 10.0  # "Each behavior took about 10 s to run" (Sec. III-B)
SESSION_MINUTES = 30.0  # "The interaction lasted for 30 min" (Sec. III-C-2)
TRIALS_PER_ITERATION = 10  # T = 10 (Sec. III-C-3)
# The paper does not report eta. With six parameters a unit-length gradient moves each
# by 1/sqrt(6) ~ 0.4 epsilon on average; 1.0 lets the policy travel the initial
# deviations of Table II (1.2-2.4 epsilon) in the ten iterations the paper saw converge
# in 15-20 min, and `attune bench adaptation --protocol mitsunaga-proxemics --eta ...`
# shows larger steps wandering more in the last quarter (docs/mitsunaga.md).
ETA = 1.0
MAX_GAZE_CYCLE_SECONDS = 10.0  # cycles of 0-10 s, 5 s on average (Sec. III-B, after [2])
LEARNED_SHARE = 0.25  # the learned value: the mean over the last quarter (Table II)


def interaction_schedule(seed: int, count: int) -> list[Interaction]:
    """The first ``count`` behaviours of a session: random, never the same twice in a row.

    Sec. III-C-2: "Except for controlling the selection not to repeat the same behavior
    twice in a row, we did not pay any special attention to the randomness". A pure function
    of the seed, so a session's log replays to the same behaviours.
    """
    if count < 0:
        raise AdaptationError(f"a schedule has a whole number of behaviours, not {count}")
    rng = generator(np.random.SeedSequence([seed, 13]))
    chosen: list[Interaction] = []
    for _ in range(count):
        pool = [i for i in INTERACTIONS if not chosen or i.key != chosen[-1].key]
        chosen.append(pool[int(rng.integers(len(pool)))])
    return chosen


def interaction_at(seed: int, index: int) -> Interaction:
    """The behaviour of the session's window ``index`` (from 0)."""
    return interaction_schedule(seed, index + 1)[index]


def gaze_cycles(
    ratio: float, seconds: float, rng: np.random.Generator
) -> list[tuple[float, float, bool]]:
    """The robot's gaze over a behaviour: (start, end, meeting the person's gaze) spans.

    Cycles last 0-10 s at random (5 s on average); the robot meets the person's gaze for
    ``ratio`` of each cycle, then averts it (Sec. III-B).
    """
    if not 0.0 <= ratio <= 1.0:
        raise AdaptationError(f"a gaze-meeting ratio lies in [0, 1], not {ratio}")
    spans: list[tuple[float, float, bool]] = []
    t = 0.0
    while t < seconds:
        cycle = float(rng.uniform(0.0, MAX_GAZE_CYCLE_SECONDS))
        meet = min(t + ratio * cycle, seconds)
        end = min(t + cycle, seconds)
        if meet > t:
            spans.append((t, meet, True))
        if end > meet:
            spans.append((meet, end, False))
        t = end if cycle > 0 else t + 1e-3
    return spans


def active_parameters(interaction: Interaction) -> tuple[str, ...]:
    """The parameters a behaviour uses: its own distance class, gaze, and its timing."""
    shared = ["gaze_meeting_ratio", "motion_speed"]
    if interaction.human_moves:
        shared.insert(1, "waiting_time")
    return (interaction.distance_parameter, *shared)


def learned_values(trace: list[tuple[float, dict[str, float]]], end: float) -> dict[str, float]:
    """The mean of each parameter over the last quarter of a session (Table II, Sec. IV).

    ``trace`` holds (start seconds, behaviour) per behaviour, in order; each counts for the
    time it ran within the last quarter.
    """
    if not trace:
        raise AdaptationError("no behaviour ran: nothing was learned")
    since = end * (1.0 - LEARNED_SHARE)
    totals = dict.fromkeys(trace[0][1], 0.0)
    weight = 0.0
    for k, (start, behaviour) in enumerate(trace):
        stop = trace[k + 1][0] if k + 1 < len(trace) else end
        seconds = max(0.0, min(stop, end) - max(start, since))
        weight += seconds
        for name, value in behaviour.items():
            totals[name] += seconds * float(value)
    if weight <= 0:
        last = trace[-1][1]
        return {name: float(v) for name, v in last.items()}
    return {name: total / weight for name, total in totals.items()}


def robot_interaction(seed: int, index: int) -> dict[str, Any]:
    """What the robot does in window ``index``: the behaviour and the parameters it uses."""
    interaction = interaction_at(seed, index)
    return {**interaction.to_json(), "active_parameters": list(active_parameters(interaction))}


MITSUNAGA_PROXEMICS = Protocol(
    name="mitsunaga-proxemics",
    title="Interaction distances, gaze, timing and speed from body signals (Mitsunaga 2008)",
    citation=MITSUNAGA + ", Sec. II-III, Table I, Fig. 2-3",
    # Mitsunaga's subjects were not split by personality: both parameter sets are the same.
    spaces={"extrovert": SPACE, "introvert": SPACE},
    scripts={
        p: {ALL_LEVELS: tuple(line for i in INTERACTIONS for line in i.lines)}
        for p in ("extrovert", "introvert")
    },
    reward="pose",
    window_seconds=BEHAVIOUR_SECONDS,
    session_minutes=SESSION_MINUTES,
    # PGRL adapts all the time (no gate: the reward is a body signal, not a performance).
    gate="off",
    learner_defaults={"pgrl": {"perturbations": TRIALS_PER_ITERATION, "eta": ETA}},
    schedule=robot_interaction,
)

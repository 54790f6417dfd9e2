"""The robot approaching problems (Sec. 4.2.1 and 4.2.2): geometry, rewards and terminations."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.approach.steering import Steering, steer

# Eq. (17) and (18).
REWARD_FAIL = -100.0  # C1 (out of the field) or C2 (into the uncomfortable / stop region)
REWARD_STEP = -1.0
REWARD_PING_IN_TARGET = 0.0  # C3 of the uncomfortable-region problem
PING_PENALTY = 4.0  # -4K for a PING outside the target region
REWARD_DISAGREEMENT = -50.0  # a step in the disagreement no-stop region
STOP_WEIGHT = 100.0  # rho_d = 100 K (d - r_d)
INSIDE_K = ("r_d", "1/r_d")


@dataclass(frozen=True)
class Approach:
    """The field, the issuer and its regions, where the robot starts (Sec. 5.2).

    Radii: uncomfortable r_u = 10 and target r_T = 20 (Sec. 4.2.1); disagreement area
    r_d = 20 with a stop region of radius 10 (Sec. 4.2.2). Heading and turning rate at the
    start are not in the paper; we start as MushroomRL's ShipSteering does (pi/2, 0).
    """

    steering: Steering = field(default_factory=Steering)
    issuer: tuple[float, float] = (110.0, 110.0)
    start: tuple[float, float] = (1.0, 1.0)
    start_heading: float = np.pi / 2
    uncomfortable_radius: float = 10.0
    target_radius: float = 20.0
    disagreement_radius: float = 20.0
    stop_radius: float = 10.0
    # Eq. (19) prints K = r_d inside the disagreement area: a stop there would be worth up
    # to +20 000 against -100 for the worst outcome, and the agent would dive to the stop
    # region. K = 1/r_d (at most +50, one no-stop step's cost) gives the conservative stop
    # at the area's frontier the paper reports (Fig. 12-13); docs/approach.md has the numbers.
    inside_k: str = "1/r_d"

    def __post_init__(self) -> None:
        f = self.steering.field
        if not (0 < self.uncomfortable_radius < self.target_radius):
            raise ValueError("the radii must satisfy 0 < uncomfortable radius < target radius")
        if not (0 < self.stop_radius < self.disagreement_radius):
            raise ValueError("the radii must satisfy 0 < stop radius < disagreement radius")
        for name, (x, y) in (("issuer", self.issuer), ("start", self.start)):
            if not (0 <= x <= f and 0 <= y <= f):
                raise ValueError(f"the {name} {(x, y)} is outside the {f:g} x {f:g} field")
        if self.distance(np.array([self.start]))[0] <= max(
            self.target_radius, self.disagreement_radius
        ):
            raise ValueError("the start must be outside the issuer's regions")
        if self.inside_k not in INSIDE_K:
            raise ValueError(f"inside_k must be one of {', '.join(INSIDE_K)}")

    @property
    def issuer_norm(self) -> float:
        """(x_I^2 + y_I^2)^(1/2), the scale of K in eq. (17) and (19)."""
        return float(np.hypot(*self.issuer))

    def distance(self, positions: np.ndarray) -> np.ndarray:
        return np.hypot(*(np.asarray(positions)[..., :2] - np.asarray(self.issuer)).T)

    def start_states(self, n: int) -> np.ndarray:
        states = np.zeros((n, 4))
        states[:, :2] = self.start
        states[:, 2] = self.start_heading
        return states


@dataclass(frozen=True)
class Outcome:
    """One action's effect on each robot: new states, reward, termination and why."""

    states: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    out_of_field: np.ndarray  # C1
    intruded: np.ndarray  # C2
    signalled: np.ndarray  # PING sent, or STOP chosen


def _rates(approach: Approach, actions: np.ndarray) -> np.ndarray:
    """Action 0 in [-1, 1] is the asked turning rate over its maximum."""
    return np.clip(actions[:, 0], -1.0, 1.0) * approach.steering.max_turn_rate


def approach_step(approach: Approach, states: np.ndarray, actions: np.ndarray) -> Outcome:
    """The uncomfortable-region problem: eq. (17), C1-C3.

    Action 1 is the logit of the probability of a PING (eq. 16); the robot pings where it
    stands when that probability is above one half. A PING inside the target region ends the
    episode there (C3); otherwise the robot steers on.
    """
    actions = np.asarray(actions, dtype=float)
    d = approach.distance(states)
    ping = actions[:, 1] > 0
    c3 = ping & (d <= approach.target_radius)
    new, out, intruded = steer(
        approach.steering,
        states,
        _rates(approach, actions),
        np.asarray(approach.issuer),
        approach.uncomfortable_radius,
    )
    new = np.where(c3[:, None], states, new)
    out, intruded = out & ~c3, intruded & ~c3
    k = d / approach.issuer_norm
    reward = np.where(
        out | intruded,
        REWARD_FAIL,
        np.where(c3, REWARD_PING_IN_TARGET, np.where(ping, -PING_PENALTY * k, REWARD_STEP)),
    )
    return Outcome(new, reward, out | intruded | c3, out, intruded, ping)


def disagreement(approach: Approach, states: np.ndarray) -> np.ndarray:
    """delta: 1 inside the disagreement area, 0 in the agreement area (Sec. 4.2.2)."""
    return (approach.distance(states) <= approach.disagreement_radius).astype(float)


def stop_reward(approach: Approach, states: np.ndarray) -> np.ndarray:
    """-rho_d of eq. (18)-(19): what stopping where each robot stands is worth."""
    d = approach.distance(states)
    inside = disagreement(approach, states) == 1
    k_inside = (
        approach.disagreement_radius
        if approach.inside_k == "r_d"
        else 1.0 / approach.disagreement_radius
    )
    k = np.where(inside, k_inside, 1.0 / approach.issuer_norm)
    return -STOP_WEIGHT * k * (d - approach.disagreement_radius)


def disagreement_step(approach: Approach, states: np.ndarray, actions: np.ndarray) -> Outcome:
    """The disagreement-area problem: eq. (18)-(19), C1-C3.

    Action 1 is the logit of the probability of STOP; the robot stops where it stands when
    that probability is above one half (C3).
    """
    actions = np.asarray(actions, dtype=float)
    stop = actions[:, 1] > 0
    new, out, intruded = steer(
        approach.steering,
        states,
        _rates(approach, actions),
        np.asarray(approach.issuer),
        approach.stop_radius,
    )
    new = np.where(stop[:, None], states, new)
    out, intruded = out & ~stop, intruded & ~stop
    in_area = disagreement(approach, new) == 1
    reward = np.where(
        out | intruded,
        REWARD_FAIL,
        np.where(
            stop,
            stop_reward(approach, states),
            np.where(in_area, REWARD_DISAGREEMENT, REWARD_STEP),
        ),
    )
    return Outcome(new, reward, out | intruded | stop, out, intruded, stop)


PROBLEMS = ("uncomfortable", "disagreement")


def observe(problem: str, approach: Approach, states: np.ndarray) -> np.ndarray:
    """The agent's state: x, y, heading, turning rate, and delta for the disagreement area."""
    if problem == "uncomfortable":
        return np.array(states, dtype=float)
    return np.column_stack([states, disagreement(approach, states)])


def robot_step(
    problem: str, approach: Approach, states: np.ndarray, actions: np.ndarray
) -> Outcome:
    if problem == "uncomfortable":
        return approach_step(approach, states, actions)
    return disagreement_step(approach, states, actions)


def observation_bounds(problem: str, approach: Approach) -> tuple[np.ndarray, np.ndarray]:
    f, w = approach.steering.field, approach.steering.max_turn_rate
    low, high = [0.0, 0.0, -np.pi, -w], [f, f, np.pi, w]
    if problem == "disagreement":
        low, high = [*low, 0.0], [*high, 1.0]
    return np.array(low), np.array(high)

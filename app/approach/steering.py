"""Ship-steering dynamics for many robots at once (MushroomRL's ShipSteering, small field)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

X, Y, HEADING, TURN_RATE = range(4)


@dataclass(frozen=True)
class Steering:
    """Constant speed, a first-order lag from the asked turning rate to the actual one.

    The paper builds on the ship steering problem (Sec. 4.2) without its equations; these are
    MushroomRL's: speed 3, time constant 5, dt 0.2 with 3 Euler steps per action, turning
    rate within +-pi/12 rad/s, field 150 x 150.
    """

    speed: float = 3.0
    time_constant: float = 5.0
    dt: float = 0.2
    substeps: int = 3
    max_turn_rate: float = np.pi / 12
    field: float = 150.0


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """The same angle in [-pi, pi)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def steer(
    steering: Steering,
    states: np.ndarray,
    asked_rate: np.ndarray,
    issuer: np.ndarray,
    keep_out: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate one action for each robot (rows of x, y, heading, turning rate).

    A robot stops at the first Euler step that leaves the field (clamped to its edge) or
    comes within ``keep_out`` of the issuer; returns the new states and those two masks.
    """
    rate = np.clip(asked_rate, -steering.max_turn_rate, steering.max_turn_rate)
    states = np.array(states, dtype=float)
    out = np.zeros(len(states), dtype=bool)
    intruded = np.zeros(len(states), dtype=bool)
    for _ in range(steering.substeps):
        moving = ~(out | intruded)
        if not moving.any():
            break
        s = states[moving]
        nxt = np.empty_like(s)
        nxt[:, X] = s[:, X] + steering.speed * np.cos(s[:, HEADING]) * steering.dt
        nxt[:, Y] = s[:, Y] + steering.speed * np.sin(s[:, HEADING]) * steering.dt
        nxt[:, HEADING] = wrap_angle(s[:, HEADING] + s[:, TURN_RATE] * steering.dt)
        nxt[:, TURN_RATE] = (
            s[:, TURN_RATE]
            + (rate[moving] - s[:, TURN_RATE]) * steering.dt / steering.time_constant
        )
        left = (nxt[:, :2] < 0).any(axis=1) | (nxt[:, :2] > steering.field).any(axis=1)
        nxt[:, :2] = np.clip(nxt[:, :2], 0.0, steering.field)
        near = np.hypot(*(nxt[:, :2] - issuer).T) < keep_out
        states[moving] = nxt
        out[moving] = left
        intruded[moving] = near & ~left
    return states, out, intruded

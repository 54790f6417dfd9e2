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
    rate = np.minimum(np.maximum(asked_rate, -steering.max_turn_rate), steering.max_turn_rate)
    states = np.asarray(states, dtype=float)
    # Positions as complex numbers: one exp gives both the cosine and the sine.
    z, heading, turn = states[:, 0] + 1j * states[:, 1], states[:, 2], states[:, 3]
    step, lag, dt = steering.speed * steering.dt, steering.dt / steering.time_constant, steering.dt
    zs, headings, turns = [], [], []
    # Explicit Euler, in MushroomRL's order: position from the old heading, heading from the
    # old turning rate. All substeps are computed; a robot keeps the first one that ends it.
    for _ in range(steering.substeps):
        z = z + step * np.exp(1j * heading)
        heading = heading + turn * dt
        turn = turn + (rate - turn) * lag
        zs.append(z)
        headings.append(heading)
        turns.append(turn)
    zs = np.array(zs)
    half = steering.field / 2
    left = (np.abs(zs.real - half) > half) | (np.abs(zs.imag - half) > half)
    near = np.abs(zs - complex(*issuer)) < keep_out
    ends = left | near
    ended = ends.any(axis=0)
    k = np.where(ended, ends.argmax(axis=0), steering.substeps - 1)
    rows = np.arange(len(states))
    z = zs[k, rows]
    out = left[k, rows]
    new = np.column_stack(
        [
            np.minimum(np.maximum(z.real, 0.0), steering.field),
            np.minimum(np.maximum(z.imag, 0.0), steering.field),
            wrap_angle(np.array(headings)[k, rows]),
            np.array(turns)[k, rows],
        ]
    )
    return new, out, near[k, rows] & ~out

"""Tabular Q-learning on the proxemics grid, many agents at once (eq. 4, Sec. 5.1)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.approach import grid as g


@dataclass(frozen=True)
class QSettings:
    """Sec. 5.1: epsilon-greedy, epsilon = alpha = 0.6, gamma = 0.9, 10 000 steps, 100 agents."""

    agents: int = 100
    steps: int = 10_000
    epsilon: float = 0.6
    alpha: float = 0.6
    gamma: float = 0.9

    def __post_init__(self) -> None:
        if self.agents < 1 or self.steps < 1:
            raise ValueError("agents and steps must be at least 1")
        for name in ("epsilon", "alpha", "gamma"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be within [0, 1]")


@dataclass(frozen=True)
class QResult:
    """Every agent's final table and its largest action value after each step."""

    q: np.ndarray  # (agents, states, actions)
    max_q: np.ndarray  # (steps, agents)
    episodes: np.ndarray  # episodes each agent finished
    successes: np.ndarray  # of which ended by a PING in the target region (C3)


def greedy(q_rows: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The best action of each row, ties broken at random."""
    best = q_rows == q_rows.max(axis=1, keepdims=True)
    return np.argmax(best * rng.random(q_rows.shape), axis=1)


def q_learning(
    grid: g.Grid,
    scenario: str,
    settings: QSettings,
    rng: np.random.Generator,
    on_progress: Callable[[int, int], None] | None = None,
) -> QResult:
    """Train ``settings.agents`` independent agents for ``settings.steps`` steps each.

    An episode that ends (C1-C3) starts again from the start cell; learning goes on.
    """
    if scenario not in g.SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(g.SCENARIOS)}")
    n = settings.agents
    agents = np.arange(n)
    q = np.zeros((n, grid.states, len(g.ACTIONS)))
    start = int(grid.index(np.asarray(grid.start)))
    s, pings = np.full(n, start), np.zeros(n, dtype=int)
    max_q = np.empty((settings.steps, n))
    episodes = np.zeros(n, dtype=int)
    successes = np.zeros(n, dtype=int)
    report_every = max(1, settings.steps // 100)
    flat = q.reshape(n * grid.states, len(g.ACTIONS))  # a view: one row per agent and state
    offset = agents * grid.states
    largest = np.zeros(n)
    for t in range(settings.steps):
        explore = rng.random(n) < settings.epsilon
        random_action = (rng.random(n) * len(g.ACTIONS)).astype(int)
        actions = np.where(explore, random_action, greedy(flat[offset + s], rng))
        out = g.step(grid, scenario, s, pings, actions, rng)
        # Eq. (4); an ended episode has no next value.
        future = np.where(out.terminated, 0.0, flat[offset + out.states].max(axis=1))
        old = flat[offset + s, actions]
        new = old + settings.alpha * (out.reward + settings.gamma * future - old)
        flat[offset + s, actions] = new
        # The table's largest value, kept without scanning it unless it went down.
        lowered = (old == largest) & (new < old)
        largest = np.maximum(largest, new)
        if lowered.any():
            largest[lowered] = q[lowered].reshape(int(lowered.sum()), -1).max(axis=1)
        max_q[t] = largest
        ended = out.terminated
        successes += ended & (actions == g.PING) & (grid.regions[out.states] == g.TARGET)
        episodes += ended
        s = np.where(ended, start, out.states)
        pings = np.where(ended, 0, out.pings_outside)
        if on_progress and ((t + 1) % report_every == 0 or t + 1 == settings.steps):
            on_progress(t + 1, settings.steps)
    return QResult(q=q, max_q=max_q, episodes=episodes, successes=successes)

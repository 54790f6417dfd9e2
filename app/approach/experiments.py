"""The paper's experiments as plain results: Sec. 5.1 (grid world) and 5.2 (robot approaching)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from app.approach import a2c
from app.approach.grid import ACTIONS, PING, TARGET, Grid
from app.approach.qlearning import QResult, QSettings, q_learning
from app.approach.robot import Approach

Progress = Callable[[int, int], None]
# Fig. 9 and 12 start the best agent "in different start positions and orientations".
HEADINGS = tuple(np.pi * k / 4 for k in range(-4, 4))
LATTICE = (1.0, 25.0, 50.0, 75.0, 100.0, 125.0, 149.0)
SIGNAL = {"uncomfortable": "PING", "disagreement": "STOP"}
PAPER_FIGURES = {
    "uncomfortable": {"returns": "Fig. 8", "trajectories": "Fig. 9", "signal": "Fig. 10"},
    "disagreement": {"returns": "Fig. 11", "trajectories": "Fig. 12", "signal": "Fig. 13"},
}


def _round(values: np.ndarray, digits: int = 4) -> list:
    return np.round(np.asarray(values, dtype=float), digits).tolist()


def grid_experiment(
    scenario: str,
    *,
    agents: int,
    steps: int,
    seed: int,
    on_progress: Progress | None = None,
) -> tuple[dict[str, Any], QResult]:
    """Sec. 5.1 in one scenario; the summary behind Fig. 7 and the raw result."""
    grid = Grid()
    settings = QSettings(agents=agents, steps=steps)
    result = q_learning(grid, scenario, settings, np.random.default_rng(seed), on_progress)
    mean_q = result.q.mean(axis=0)  # (states, actions), averaged over agents as Fig. 7d-i
    ping = mean_q[:, PING]
    target = grid.regions == TARGET
    positive = np.flatnonzero(ping > 0)
    every = max(1, steps // 1000)
    return {
        "experiment": "grid",
        "scenario": scenario,
        "seed": seed,
        "settings": asdict(settings),
        "grid": asdict(grid),
        "max_q": {
            "step": list(range(1, steps + 1, every)),
            "mean": _round(result.max_q.mean(axis=1)[::every]),
            "min": _round(result.max_q.min(axis=1)[::every]),
            "max": _round(result.max_q.max(axis=1)[::every]),
        },
        "final_q": {
            name: _round(mean_q[:, a].reshape(grid.rows, grid.cols))
            for a, name in enumerate(ACTIONS)
        },
        "ping": {
            "cells_above_zero": [list(divmod(int(s), grid.cols)) for s in positive],
            "above_zero_outside_target": int((ping[~target] > 0).sum()),
            "above_zero_in_target": int((ping[target] > 0).sum()),
            "target_cells": int(target.sum()),
            "only_in_target": bool((ping[~target] <= 0).all() and (ping[target] > 0).any()),
        },
        "episodes_per_agent": float(result.episodes.mean()),
        "success_share": float(result.successes.sum() / max(result.episodes.sum(), 1)),
    }, result


def start_states(approach: Approach) -> np.ndarray:
    """A lattice of starts outside the issuer's regions, each in eight headings."""
    keep_out = max(approach.target_radius, approach.disagreement_radius) + 5
    starts = [
        (x, y, h, 0.0)
        for h in HEADINGS
        for x in LATTICE
        for y in LATTICE
        if np.hypot(x - approach.issuer[0], y - approach.issuer[1]) > keep_out
    ]
    return np.array(starts)


def best_agent(result: a2c.A2CResult) -> int:
    """The agent with the highest validation return over the last quarter of its episodes."""
    tail = max(1, len(result.valid_returns) // 4)
    return int(result.valid_returns[-tail:].mean(axis=0).argmax())


def _curve(returns: np.ndarray) -> dict[str, list]:
    return {"mean": _round(returns.mean(axis=1), 3), "std": _round(returns.std(axis=1), 3)}


def signal_radius(path: np.ndarray, prob: np.ndarray, approach: Approach, success: np.ndarray):
    """How far from the issuer the best agent's PING/STOP becomes likely (P > 1/2).

    Per successful trajectory: the largest distance at which the policy's probability of
    the signal exceeds one half; the median over trajectories, or None without any.
    """
    radii = []
    for k in np.flatnonzero(success):
        d = approach.distance(path[:, k])
        likely = prob[:, k] > 0.5
        if likely.any():
            radii.append(float(d[likely].max()))
    return (float(np.median(radii)) if radii else None), len(radii)


def compliance(path: np.ndarray, length: np.ndarray, approach: Approach, radius: float) -> float:
    """Share of steps outside ``radius`` of the issuer (personal-space compliance, SocNavGym)."""
    d = np.hypot(path[..., 0] - approach.issuer[0], path[..., 1] - approach.issuer[1])
    steps = np.arange(len(path))[:, None]
    counted = (steps >= 1) & (steps <= length[None, :])
    return float(((d >= radius) & counted).sum() / max(counted.sum(), 1))


def train_experiment(
    problem: str,
    *,
    agents: int,
    episodes: int,
    seed: int,
    steps: int = a2c.EPISODE_STEPS,
    approach: Approach | None = None,
    on_progress: Progress | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Sec. 5.2: train, validate, and roll the best agent out from many starts."""
    approach = approach or Approach()
    settings = a2c.A2CSettings(agents=agents, episodes=episodes, steps=steps)
    rng = np.random.default_rng(seed)
    trained, result = a2c.train(problem, approach, settings, rng, on_progress)
    return evaluate(trained, result, seed=seed)


def evaluate(
    trained: a2c.A2C, result: a2c.A2CResult, *, seed: int
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The summary of a trained run: its curves and the best agent's rollouts (Fig. 8-13)."""
    problem, approach, settings = trained.problem, trained.approach, trained.settings
    steps = settings.steps
    best = best_agent(result)
    starts = start_states(approach)
    path, prob, outcome, length = a2c.rollouts(trained, best, starts, steps)
    success = outcome == 1
    radius, counted = signal_radius(path, prob, approach, success)
    zone = approach.target_radius if problem == "uncomfortable" else approach.disagreement_radius
    keep_out = approach.uncomfortable_radius if problem == "uncomfortable" else approach.stop_radius
    summary = {
        "experiment": "train",
        "env": problem,
        "seed": seed,
        "settings": {**asdict(settings), "std": list(settings.std)},
        "approach": {
            "issuer": list(approach.issuer),
            "start": list(approach.start),
            "start_heading": approach.start_heading,
            "uncomfortable_radius": approach.uncomfortable_radius,
            "target_radius": approach.target_radius,
            "disagreement_radius": approach.disagreement_radius,
            "stop_radius": approach.stop_radius,
            "inside_k": approach.inside_k,
        },
        "returns": {
            "train": _curve(result.train_returns),
            "validation": _curve(result.valid_returns),
        },
        "validation_success_share": _round((result.valid_outcomes == 1).mean(axis=1), 3),
        "validation_failure_share": _round((result.valid_outcomes == -1).mean(axis=1), 3),
        "best_agent": best,
        "rollouts": {
            "starts": len(starts),
            "successes": int(success.sum()),
            "failures": int((outcome == -1).sum()),
            "signal": SIGNAL[problem],
            "signal_radius": radius,
            "signal_radius_trajectories": counted,
            "zone_radius": zone,
            "overestimates_zone": None if radius is None else bool(radius > zone),
            "compliance": compliance(path, length, approach, keep_out),
            "keep_out_radius": keep_out,
        },
        "paper_figures": PAPER_FIGURES[problem],
    }
    arrays = {"path": path, "prob": prob, "outcome": outcome, "length": length, "starts": starts}
    return summary, arrays

"""The proxemics grid world (Millán-Arias et al., Sec. 4.1, 5.1), for many agents at once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UP, DOWN, LEFT, RIGHT, PING = range(5)
ACTIONS = ("UP", "DOWN", "LEFT", "RIGHT", "PING")
# Row and column change of each action; PING stays in place.
MOVES = np.array([[-1, 0], [1, 0], [0, -1], [0, 1], [0, 0]])
SCENARIOS = ("S1", "S2", "S3")
REGIONS = np.array(["issuer", "uncomfortable", "target", "outside"])

# Eq. (15), the environment's reward.
REWARD_END_BADLY = -1.0  # C1 (reached the issuer) or C2 (fifth PING outside the target region)
REWARD_UNCOMFORTABLE = -0.8
REWARD_PING_OUTSIDE = -0.4
REWARD_PING_IN_TARGET = 1.0  # C3
REWARD_STEP = -0.1


@dataclass(frozen=True)
class Grid:
    """The 10 x 12 grid with the issuer at (6, 8) and the start at (0, 0) (Sec. 4.1).

    Cells are (row, column). The uncomfortable region is the square ring of cells within
    ``uncomfortable`` cells of the issuer (Chebyshev distance), the target region the ring
    ``target`` cells wide around it; the paper draws them (Fig. 4) one cell wide each.
    """

    rows: int = 10
    cols: int = 12
    issuer: tuple[int, int] = (6, 8)
    start: tuple[int, int] = (0, 0)
    uncomfortable: int = 1
    target: int = 1
    max_pings_outside: int = 5  # condition C2

    def __post_init__(self) -> None:
        for name, (r, c) in (("issuer", self.issuer), ("start", self.start)):
            if not (0 <= r < self.rows and 0 <= c < self.cols):
                raise ValueError(
                    f"the {name} {(r, c)} is outside the {self.rows} x {self.cols} grid"
                )
        if self.ring(np.array([self.start]))[0] != "outside":
            raise ValueError("the start must be outside the issuer's regions")

    @property
    def states(self) -> int:
        return self.rows * self.cols

    def index(self, cells: np.ndarray) -> np.ndarray:
        """The state number of each (row, column)."""
        return cells[..., 0] * self.cols + cells[..., 1]

    def cells(self) -> np.ndarray:
        """Every cell, in state-number order."""
        r, c = np.divmod(np.arange(self.states), self.cols)
        return np.stack([r, c], axis=-1)

    def chebyshev(self, cells: np.ndarray) -> np.ndarray:
        return np.abs(cells - np.asarray(self.issuer)).max(axis=-1)

    def in_target(self, cells: np.ndarray) -> np.ndarray:
        d = self.chebyshev(cells)
        return (d > self.uncomfortable) & (d <= self.uncomfortable + self.target)

    def in_uncomfortable(self, cells: np.ndarray) -> np.ndarray:
        d = self.chebyshev(cells)
        return (d >= 1) & (d <= self.uncomfortable)

    def ring(self, cells: np.ndarray) -> np.ndarray:
        """'issuer', 'uncomfortable', 'target' or 'outside' for each cell."""
        d = self.chebyshev(cells)
        code = (
            (d > 0).astype(int) + (d > self.uncomfortable) + (d > self.uncomfortable + self.target)
        )
        return REGIONS[code]

    def l1_to_issuer(self, cells: np.ndarray) -> np.ndarray:
        return np.abs(cells - np.asarray(self.issuer)).sum(axis=-1)


def issuer_reward(
    grid: Grid, scenario: str, cells: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """What the issuer answers to a PING from each cell (Sec. 5.1, scenarios S1-S3)."""
    if scenario == "S1":
        return np.zeros(len(cells))
    if scenario == "S2":
        return rng.uniform(-1.0, 1.0, len(cells))
    if scenario == "S3":
        start = grid.l1_to_issuer(np.asarray(grid.start))
        return -grid.l1_to_issuer(cells) / start
    raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")


@dataclass(frozen=True)
class GridStep:
    """What one step did to every agent."""

    cells: np.ndarray
    pings_outside: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray


def step(
    grid: Grid,
    scenario: str,
    cells: np.ndarray,
    pings_outside: np.ndarray,
    actions: np.ndarray,
    rng: np.random.Generator,
) -> GridStep:
    """One step for each agent: move (walls stop it), or PING; reward eq. (14)-(15), C1-C3."""
    actions = np.asarray(actions)
    moved = np.clip(cells + MOVES[actions], 0, [grid.rows - 1, grid.cols - 1])
    ping = actions == PING
    target = grid.in_target(moved)
    ping_outside = ping & ~target
    pings = pings_outside + ping_outside
    c1 = grid.chebyshev(moved) == 0
    c2 = ping_outside & (pings >= grid.max_pings_outside)
    c3 = ping & target
    # Eq. (15): the first case that holds, in the paper's order.
    reward = np.select(
        [c1 | c2, grid.in_uncomfortable(moved), ping_outside, c3],
        [REWARD_END_BADLY, REWARD_UNCOMFORTABLE, REWARD_PING_OUTSIDE, REWARD_PING_IN_TARGET],
        REWARD_STEP,
    )
    # Eq. (14): the issuer adds its answer to every PING.
    if ping.any():
        reward = reward + np.where(ping, issuer_reward(grid, scenario, moved, rng), 0.0)
    return GridStep(moved, pings, reward, c1 | c2 | c3)

"""The proxemics grid world (Millán-Arias et al., Sec. 4.1, 5.1), for many agents at once."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

UP, DOWN, LEFT, RIGHT, PING = range(5)
ACTIONS = ("UP", "DOWN", "LEFT", "RIGHT", "PING")
# Row and column change of each action; PING stays in place.
MOVES = np.array([[-1, 0], [1, 0], [0, -1], [0, 1], [0, 0]])
SCENARIOS = ("S1", "S2", "S3")
REGIONS = np.array(["issuer", "uncomfortable", "target", "outside"])
ISSUER, UNCOMFORTABLE, TARGET, OUTSIDE = range(4)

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

    def region_codes(self, cells: np.ndarray) -> np.ndarray:
        """ISSUER, UNCOMFORTABLE, TARGET or OUTSIDE for each cell."""
        d = self.chebyshev(cells)
        inner, outer = self.uncomfortable, self.uncomfortable + self.target
        return (d > 0).astype(int) + (d > inner) + (d > outer)

    def ring(self, cells: np.ndarray) -> np.ndarray:
        """'issuer', 'uncomfortable', 'target' or 'outside' for each cell."""
        return REGIONS[self.region_codes(cells)]

    @cached_property
    def regions(self) -> np.ndarray:
        """The region code of every state."""
        return self.region_codes(self.cells())

    @cached_property
    def moves(self) -> np.ndarray:
        """The state each action leads to from every state (S, 5); walls stop a move."""
        cells = self.cells()[:, None, :] + MOVES[None, :, :]
        return self.index(np.clip(cells, 0, [self.rows - 1, self.cols - 1]))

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

    states: np.ndarray
    pings_outside: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray


def step(
    grid: Grid,
    scenario: str,
    states: np.ndarray,
    pings_outside: np.ndarray,
    actions: np.ndarray,
    rng: np.random.Generator,
) -> GridStep:
    """One step for each agent: move (walls stop it), or PING; reward eq. (14)-(15), C1-C3."""
    actions = np.asarray(actions)
    moved = grid.moves[states, actions]
    region = grid.regions[moved]
    ping = actions == PING
    ping_outside = ping & (region != TARGET)
    pings = pings_outside + ping_outside
    c2 = ping_outside & (pings >= grid.max_pings_outside)
    c3 = ping & (region == TARGET)
    ends_badly = (region == ISSUER) | c2  # C1 or C2
    # Eq. (15): the first case that holds, in the paper's order.
    reward = np.where(
        ends_badly,
        REWARD_END_BADLY,
        np.where(
            region == UNCOMFORTABLE,
            REWARD_UNCOMFORTABLE,
            np.where(
                ping_outside,
                REWARD_PING_OUTSIDE,
                np.where(c3, REWARD_PING_IN_TARGET, REWARD_STEP),
            ),
        ),
    )
    # Eq. (14): the issuer adds its answer to every PING.
    if ping.any():
        answer = issuer_reward(grid, scenario, grid.cells()[moved], rng)
        reward = reward + np.where(ping, answer, 0.0)
    return GridStep(moved, pings, reward, ends_badly | c3)

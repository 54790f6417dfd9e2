"""The three Gymnasium environments, registered on import; each wraps the many-agent dynamics."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from app.approach import ENVIRONMENTS, EPISODE_STEPS
from app.approach import grid as g
from app.approach.robot import Approach, observation_bounds, observe, robot_step


class ProxemicGridEnv(gym.Env):
    """attune/ProxemicGrid-v0: the proxemics grid world (Sec. 4.1), scenario S1, S2 or S3."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, scenario: str = "S3", **grid: Any) -> None:
        if scenario not in g.SCENARIOS:
            raise ValueError(f"unknown scenario {scenario!r}; choose one of S1, S2, S3")
        self.scenario = scenario
        self.grid = g.Grid(**grid)
        self.observation_space = spaces.Discrete(self.grid.states)
        self.action_space = spaces.Discrete(len(g.ACTIONS))
        self._state = self.grid.index(np.array([self.grid.start]))
        self._pings = np.zeros(1, dtype=int)

    def _info(self) -> dict[str, Any]:
        state = int(self._state[0])
        return {
            "cell": divmod(state, self.grid.cols),
            "region": str(g.REGIONS[self.grid.regions[state]]),
            "pings_outside": int(self._pings[0]),
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._state = self.grid.index(np.array([self.grid.start]))
        self._pings = np.zeros(1, dtype=int)
        return int(self._state[0]), self._info()

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not one of 0-4 ({', '.join(g.ACTIONS)})")
        out = g.step(
            self.grid, self.scenario, self._state, self._pings, np.array([action]), self.np_random
        )
        self._state, self._pings = out.states, out.pings_outside
        return (
            int(self._state[0]),
            float(out.reward[0]),
            bool(out.terminated[0]),
            False,
            self._info(),
        )


class _RobotEnv(gym.Env):
    """A robot on ship-steering dynamics approaching the issuer (Sec. 4.2)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    problem = "uncomfortable"

    def __init__(self, **approach: Any) -> None:
        self.approach = Approach(**approach)
        low, high = observation_bounds(self.problem, self.approach)
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        # Turning rate over its maximum, and the logit of the PING (or STOP) probability.
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._states = self.approach.start_states(1)

    def _obs(self) -> np.ndarray:
        return observe(self.problem, self.approach, self._states)[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Options: ``position`` (x, y) and ``heading`` to start elsewhere (Fig. 9, 12)."""
        super().reset(seed=seed)
        self._states = self.approach.start_states(1)
        options = options or {}
        if "position" in options:
            x, y = (float(v) for v in options["position"])
            f = self.approach.steering.field
            if not (0 <= x <= f and 0 <= y <= f):
                raise ValueError(f"position {(x, y)} is outside the {f:g} x {f:g} field")
            self._states[0, :2] = (x, y)
        if "heading" in options:
            self._states[0, 2] = float(options["heading"])
        return self._obs(), {"distance": float(self.approach.distance(self._states)[0])}

    def step(self, action):
        action = np.asarray(action, dtype=float).reshape(1, 2)
        out = robot_step(self.problem, self.approach, self._states, action)
        self._states = out.states
        info = {
            "distance": float(self.approach.distance(self._states)[0]),
            "out_of_field": bool(out.out_of_field[0]),
            "intruded": bool(out.intruded[0]),
            "signalled": bool(out.signalled[0]),
        }
        return self._obs(), float(out.reward[0]), bool(out.terminated[0]), False, info


class RobotApproachEnv(_RobotEnv):
    """attune/RobotApproach-v0: approach without entering the uncomfortable region (Sec. 4.2.1)."""

    problem = "uncomfortable"


class RobotApproachDisagreementEnv(_RobotEnv):
    """attune/RobotApproachDisagreement-v0: approach and STOP near the disagreement area (4.2.2)."""

    problem = "disagreement"


for _id, _entry in ENVIRONMENTS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=EPISODE_STEPS)

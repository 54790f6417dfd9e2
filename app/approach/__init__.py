"""Learning to approach without invading personal space (Millán-Arias et al.)."""

from __future__ import annotations

import gymnasium as gym

# Sec. 5.2: episodes of 1000 steps.
EPISODE_STEPS = 1000

ENVIRONMENTS = {
    "attune/ProxemicGrid-v0": "app.approach.envs:ProxemicGridEnv",
    "attune/RobotApproach-v0": "app.approach.envs:RobotApproachEnv",
    "attune/RobotApproachDisagreement-v0": "app.approach.envs:RobotApproachDisagreementEnv",
}

for _id, _entry in ENVIRONMENTS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=EPISODE_STEPS)

"""Learning to approach without invading personal space (Millán-Arias et al.).

Importing ``app.approach.envs`` registers the environments with Gymnasium; this package
itself imports neither gymnasium nor numpy, so that ``attune --help`` stays quick.
"""

from __future__ import annotations

# Sec. 5.2: episodes of 1000 steps.
EPISODE_STEPS = 1000

ENVIRONMENTS = {
    "attune/ProxemicGrid-v0": "app.approach.envs:ProxemicGridEnv",
    "attune/RobotApproach-v0": "app.approach.envs:RobotApproachEnv",
    "attune/RobotApproachDisagreement-v0": "app.approach.envs:RobotApproachDisagreementEnv",
}

"""`attune bench approach`: environment steps per second, our vectorised A2C against SB3's."""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

from app.arguments import non_negative_int, positive_int

ENV_ID = "attune/RobotApproach-v0"

# gymnasium, numpy and the approach package are imported by the measurements that use them, so
# that declaring this command costs `attune --help` nothing.


def gym_env_rate(steps: int, seed: int) -> float:
    """One registered environment through gym.make (its wrappers included), random actions."""
    import gymnasium as gym

    import app.approach.envs  # noqa: F401  (registers the environments)

    env = gym.make(ENV_ID)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    started = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - started)


def batch_dynamics_rate(agents: int, steps: int, seed: int) -> float:
    """The many-robot dynamics alone: robot steps per second for ``agents`` robots."""
    import numpy as np

    from app.approach.robot import Approach, robot_step

    approach = Approach()
    rng = np.random.default_rng(seed)
    states = approach.start_states(agents)
    ticks = max(1, steps // agents)
    started = time.perf_counter()
    for _ in range(ticks):
        out = robot_step("uncomfortable", approach, states, rng.uniform(-1, 1, (agents, 2)))
        states = np.where(out.terminated[:, None], approach.start_states(agents), out.states)
    return ticks * agents / (time.perf_counter() - started)


def ours_rate(agents: int, steps: int, seed: int) -> float:
    """Our A2C learning (updates every 10 steps), training and validation: steps per second."""
    import numpy as np

    from app.approach.a2c import A2CSettings, train
    from app.approach.robot import Approach

    rng = np.random.default_rng(seed)
    settings = A2CSettings(agents=agents, episodes=1)
    done = 0
    started = time.perf_counter()
    while done < steps:
        done += train("uncomfortable", Approach(), settings, rng)[1].steps
    return done / (time.perf_counter() - started)


def sb3_rate(agents: int, steps: int, seed: int) -> float | None:
    """Stable-Baselines3's A2C with the same networks on ``agents`` environments, if installed."""
    try:
        import gymnasium as gym
        import torch
        from stable_baselines3 import A2C as SB3A2C
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv
    except ImportError:
        return None
    import app.approach.envs  # noqa: F401  (registers the environments)

    torch.set_num_threads(1)  # the machine's other core stays for everything else, as ours
    env = DummyVecEnv([lambda: Monitor(gym.make(ENV_ID))] * agents)
    env.seed(seed)
    model = SB3A2C(
        "MlpPolicy",
        env,
        n_steps=10,
        gamma=0.9,
        learning_rate=0.0007,
        policy_kwargs={
            "net_arch": {"pi": [256], "vf": [256]},
            "activation_fn": torch.nn.Tanh,
            "log_std_init": math.log(1.0),
        },
        seed=seed,
        device="cpu",
    )
    started = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model.num_timesteps / (time.perf_counter() - started)


def run_benchmark(*, agents: int, steps: int, seed: int, rounds: int = 2) -> dict[str, Any]:
    """Ours and SB3's alternately, ``rounds`` times each; the best rate of each counts."""
    ours, sb3 = 0.0, None
    for _ in range(rounds):
        ours = max(ours, ours_rate(agents, steps, seed))
        rate = sb3_rate(agents, steps, seed)
        sb3 = None if rate is None else max(sb3 or 0.0, rate)
    return {
        "agents": agents,
        "steps": steps,
        "rounds": rounds,
        "gym_env_steps_per_s": gym_env_rate(min(steps, 20_000), seed),
        "batch_dynamics_steps_per_s": batch_dynamics_rate(agents, steps, seed),
        "ours_a2c_steps_per_s": ours,
        "sb3_a2c_steps_per_s": sb3,
        "ours_over_sb3": None if sb3 is None else ours / sb3,
    }


def format_result(r: dict[str, Any]) -> str:
    lines = [
        f"attune/RobotApproach-v0, {r['agents']} agents, {r['steps']} environment steps a run, "
        f"best of {r['rounds']} runs each",
        f"  gym.make env, one robot, random actions   {r['gym_env_steps_per_s']:>10,.0f} steps/s",
        f"  batch dynamics, {r['agents']:>3} robots at once       "
        f"{r['batch_dynamics_steps_per_s']:>10,.0f} steps/s",
        f"  our A2C, {r['agents']:>3} agents learning             "
        f"{r['ours_a2c_steps_per_s']:>10,.0f} steps/s",
    ]
    if r["sb3_a2c_steps_per_s"] is None:
        lines.append("  Stable-Baselines3 A2C: not installed (pip install -e '.[approach-sb3]')")
    else:
        lines.append(
            f"  Stable-Baselines3 A2C, {r['agents']:>3} envs            "
            f"{r['sb3_a2c_steps_per_s']:>10,.0f} steps/s"
        )
        lines.append(f"  ours / SB3: {r['ours_over_sb3']:.1f} x")
    return "\n".join(lines)


def cmd_bench_approach(args: argparse.Namespace) -> int:
    result = run_benchmark(agents=args.agents, steps=args.steps, seed=args.seed, rounds=args.rounds)
    print(json.dumps(result, indent=2) if args.json else format_result(result))
    return 0


def add_bench(benches) -> None:
    """``attune bench approach``."""
    bench = benches.add_parser(
        "approach",
        help="environment steps per second: our vectorised A2C against Stable-Baselines3's",
        description="Runs our A2C and (when the approach-sb3 extra is installed) "
        "Stable-Baselines3's A2C with the same networks (tanh, 256 hidden units, updates every "
        "10 steps) on attune/RobotApproach-v0 in the same process, and the raw environment.",
    )
    bench.add_argument("--agents", type=positive_int, default=20, help="agents / envs (default 20)")
    bench.add_argument(
        "--steps", type=positive_int, default=10_000, help="environment steps a run (10000)"
    )
    bench.add_argument("--rounds", type=positive_int, default=2, help="runs of each (default 2)")
    bench.add_argument("--seed", type=non_negative_int, default=7, help="random seed (default 7)")
    bench.add_argument("--json", action="store_true", help="print JSON instead of a table")
    bench.set_defaults(run=cmd_bench_approach)

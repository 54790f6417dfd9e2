"""Advantage actor-critic in numpy, many independent agents at once (Sec. 3.2 and 5.2)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.approach import EPISODE_STEPS
from app.approach.robot import Approach, observation_bounds, observe, robot_step

ACTOR = ("w1", "b1", "w2", "b2")


@dataclass(frozen=True)
class A2CSettings:
    """Sec. 5.2: tanh MLPs of 256 units, lr 0.0007, gamma 0.9, std (1.5, 0.5), updates every 10.

    The optimiser (RMSprop, alpha 0.99, eps 1e-5), the value-loss weight 0.5 and the gradient
    norm limit 0.5 are not in the paper: they are the A2C defaults its learning rate comes from.
    """

    agents: int = 20
    episodes: int = 10_000
    steps: int = EPISODE_STEPS
    hidden: int = 256
    learning_rate: float = 0.0007
    gamma: float = 0.9
    std: tuple[float, float] = (1.5, 0.5)
    update_every: int = 10
    rms_alpha: float = 0.99
    rms_eps: float = 1e-5
    value_weight: float = 0.5
    max_grad_norm: float = 0.5

    def __post_init__(self) -> None:
        for name in ("agents", "episodes", "steps", "hidden", "update_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1")
        if not 0 < self.gamma <= 1 or self.learning_rate <= 0 or min(self.std) <= 0:
            raise ValueError("gamma must be in (0, 1], the learning rate and std positive")


def xavier(rng: np.random.Generator, agents: int, fan_in: int, fan_out: int) -> np.ndarray:
    """Glorot & Bengio's uniform initialisation, the paper's [50]."""
    limit = math.sqrt(6.0 / (fan_in + fan_out))
    return rng.uniform(-limit, limit, (agents, fan_in, fan_out))


def mlp(rng: np.random.Generator, agents: int, inputs: int, hidden: int, outputs: int) -> dict:
    return {
        "w1": xavier(rng, agents, inputs, hidden),
        "b1": np.zeros((agents, 1, hidden)),
        "w2": xavier(rng, agents, hidden, outputs),
        "b2": np.zeros((agents, 1, outputs)),
    }


def forward(net: dict, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outputs and hidden activations for inputs of shape (agents, batch, inputs)."""
    h = np.tanh(x @ net["w1"] + net["b1"])
    return h @ net["w2"] + net["b2"], h


def backward(net: dict, x: np.ndarray, h: np.ndarray, grad_out: np.ndarray) -> dict:
    """Gradients of every weight given the gradient at the outputs."""
    grad_h = (grad_out @ net["w2"].transpose(0, 2, 1)) * (1.0 - h * h)
    return {
        "w1": x.transpose(0, 2, 1) @ grad_h,
        "b1": grad_h.sum(axis=1, keepdims=True),
        "w2": h.transpose(0, 2, 1) @ grad_out,
        "b2": grad_out.sum(axis=1, keepdims=True),
    }


def probability_positive(mean: np.ndarray, std: float) -> np.ndarray:
    """P(mean + std * N(0, 1) > 0): how likely the policy sends PING (or STOP)."""
    z = np.asarray(mean) / (std * math.sqrt(2.0))
    return 0.5 * (1.0 + np.vectorize(math.erf, otypes=[float])(z))


class A2C:
    """Many independent A2C agents, each with its own actor, critic and robot."""

    def __init__(
        self,
        problem: str,
        approach: Approach,
        settings: A2CSettings,
        rng: np.random.Generator,
    ) -> None:
        self.problem, self.approach, self.settings, self.rng = problem, approach, settings, rng
        self.low, self.high = observation_bounds(problem, approach)
        inputs, n = len(self.low), settings.agents
        self.actor = mlp(rng, n, inputs, settings.hidden, 2)
        self.critic = mlp(rng, n, inputs, settings.hidden, 1)
        self._square = {
            id(net): {k: np.zeros_like(v) for k, v in net.items()}
            for net in (self.actor, self.critic)
        }
        self.std = np.asarray(settings.std, dtype=float)

    def features(self, obs: np.ndarray) -> np.ndarray:
        """Each state variable scaled to [-1, 1] by its bounds, for the tanh layer."""
        return 2.0 * (obs - self.low) / (self.high - self.low) - 1.0

    def mean_action(self, obs: np.ndarray, agents: slice | list[int] | None = None) -> np.ndarray:
        """The policy's mean for observations of shape (agents, batch, inputs)."""
        net = self.actor if agents is None else {k: v[agents] for k, v in self.actor.items()}
        return forward(net, self.features(obs))[0]

    def _rmsprop(self, net: dict, grads: dict) -> None:
        s = self.settings
        norm = np.sqrt(sum((g * g).sum(axis=(1, 2)) for g in grads.values()))
        scale = np.minimum(1.0, s.max_grad_norm / (norm + 1e-6))[:, None, None]
        square = self._square[id(net)]
        for k, g in grads.items():
            g = g * scale
            square[k] *= s.rms_alpha
            square[k] += (1.0 - s.rms_alpha) * g * g
            net[k] -= s.learning_rate * g / (np.sqrt(square[k]) + s.rms_eps)

    def update(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        valid: np.ndarray,
        last_obs: np.ndarray,
        bootstrap: np.ndarray,
    ) -> None:
        """One A2C step from a rollout of shape (agents, T, ...): n-step returns, eq. (13)."""
        s = self.settings
        x = self.features(obs)
        values, h_critic = forward(self.critic, x)
        last_value = forward(self.critic, self.features(last_obs[:, None, :]))[0][:, 0, 0]
        returns = np.empty_like(rewards)
        running = np.where(bootstrap, last_value, 0.0)
        for t in range(rewards.shape[1] - 1, -1, -1):
            running = np.where(valid[:, t], rewards[:, t] + s.gamma * running, running)
            returns[:, t] = running
        weight = valid / np.maximum(valid.sum(axis=1, keepdims=True), 1)
        advantage = (returns - values[..., 0]) * weight
        # Critic: value_weight * mean (R - V)^2; actor: -mean(A log pi(u | x)).
        grad_v = (-2.0 * s.value_weight * advantage)[..., None]
        self._rmsprop(self.critic, backward(self.critic, x, h_critic, grad_v))
        mean, h_actor = forward(self.actor, x)
        grad_mean = -advantage[..., None] * (actions - mean) / self.std**2
        self._rmsprop(self.actor, backward(self.actor, x, h_actor, grad_mean))

    def episode(self, learn: bool, count_steps: bool = False):
        """One episode for every agent from the start; its discounted return and outcome.

        Outcome: 1 success (C3), -1 failure (C1 or C2), 0 still going after ``steps``. With
        ``count_steps``, the number of environment steps the agents took instead.
        """
        s, n = self.settings, self.settings.agents
        states = self.approach.start_states(n)
        done = np.zeros(n, dtype=bool)
        outcome = np.zeros(n)
        returns, discount = np.zeros(n), 1.0
        buffer: list[tuple[np.ndarray, ...]] = []
        taken = 0
        for t in range(s.steps):
            obs = observe(self.problem, self.approach, states)
            mean = self.mean_action(obs[:, None, :])[:, 0]
            actions = mean + self.std * self.rng.standard_normal((n, 2))
            out = robot_step(self.problem, self.approach, states, actions)
            live = ~done
            reward = np.where(live, out.reward, 0.0)
            returns += discount * reward
            discount *= s.gamma
            ended = out.terminated & live
            outcome[ended] = np.where(out.out_of_field | out.intruded, -1.0, 1.0)[ended]
            states = np.where(live[:, None], out.states, states)
            done = done | ended
            if learn:
                buffer.append((obs, actions, reward, live))
                if len(buffer) == s.update_every or done.all() or t == s.steps - 1:
                    o, a, r, v = (np.stack(parts, axis=1) for parts in zip(*buffer, strict=True))
                    last = observe(self.problem, self.approach, states)
                    self.update(o, a, r, v, last, ~done)
                    buffer = []
            taken += int(live.sum())
            if done.all():
                break
        return taken if count_steps else (returns, outcome)


@dataclass(frozen=True)
class A2CResult:
    """Discounted returns and outcomes per episode and agent, training and validation."""

    train_returns: np.ndarray  # (episodes, agents)
    valid_returns: np.ndarray
    valid_outcomes: np.ndarray


def train(
    problem: str,
    approach: Approach,
    settings: A2CSettings,
    rng: np.random.Generator,
    on_progress: Callable[[int, int], None] | None = None,
) -> tuple[A2C, A2CResult]:
    """Sec. 5.2: each episode a training phase (weights updated) then a validation phase."""
    agents = A2C(problem, approach, settings, rng)
    shape = (settings.episodes, settings.agents)
    train_returns, valid_returns, valid_outcomes = np.empty(shape), np.empty(shape), np.empty(shape)
    for e in range(settings.episodes):
        train_returns[e] = agents.episode(learn=True)[0]
        valid_returns[e], valid_outcomes[e] = agents.episode(learn=False)
        if on_progress:
            on_progress(e + 1, settings.episodes)
    return agents, A2CResult(train_returns, valid_returns, valid_outcomes)


def rollouts(
    agents: A2C, agent: int, states: np.ndarray, steps: int = EPISODE_STEPS
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One agent's mean policy from many start states at once (Fig. 9-10, 12-13).

    Returns the positions (steps + 1, starts, 2), the probability that the stochastic policy
    sends its PING or STOP at each of them, each start's outcome (1, -1 or 0) and how many
    steps it took (positions after its end repeat its last one).
    """
    n = len(states)
    states = np.array(states, dtype=float)
    done = np.zeros(n, dtype=bool)
    outcome = np.zeros(n)
    length = np.zeros(n, dtype=int)
    path, prob = [states[:, :2].copy()], []
    for _ in range(steps):
        obs = observe(agents.problem, agents.approach, states)
        mean = agents.mean_action(obs[None], [agent])[0]
        prob.append(probability_positive(mean[:, 1], agents.std[1]))
        out = robot_step(agents.problem, agents.approach, states, mean)
        live = ~done
        length += live
        ended = out.terminated & live
        outcome[ended] = np.where(out.out_of_field | out.intruded, -1.0, 1.0)[ended]
        states = np.where(live[:, None], out.states, states)
        done |= ended
        path.append(states[:, :2].copy())
        if done.all():
            break
    prob.append(prob[-1])
    return np.stack(path), np.stack(prob), outcome, length

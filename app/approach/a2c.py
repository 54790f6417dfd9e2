"""Advantage actor-critic in numpy, many independent agents at once (Sec. 3.2 and 5.2)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.approach import EPISODE_STEPS
from app.approach.robot import Approach, observation_bounds, observe, robot_step

ACTOR = ("w1", "b1", "w2", "b2")
NETWORK_DTYPE = np.float32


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


def xavier(
    rng: np.random.Generator, agents: int, fan_in: int, fan_out: int, dtype=np.float64
) -> np.ndarray:
    """Glorot & Bengio's uniform initialisation, the paper's [50]."""
    limit = math.sqrt(6.0 / (fan_in + fan_out))
    return rng.uniform(-limit, limit, (agents, fan_in, fan_out)).astype(dtype)


def mlp(
    rng: np.random.Generator, agents: int, inputs: int, hidden: int, outputs: int, dtype=np.float64
) -> dict:
    return {
        "w1": xavier(rng, agents, inputs, hidden, dtype),
        "b1": np.zeros((agents, 1, hidden), dtype),
        "w2": xavier(rng, agents, hidden, outputs, dtype),
        "b2": np.zeros((agents, 1, outputs), dtype),
    }


def flattened(net: dict) -> tuple[dict, np.ndarray]:
    """The same weights as views of one (agents, weights) array, in ACTOR order."""
    agents = len(net["w1"])
    flat = np.concatenate([net[k].reshape(agents, -1) for k in ACTOR], axis=1)
    views, at = {}, 0
    for k in ACTOR:
        size = net[k][0].size
        views[k] = flat[:, at : at + size].reshape(net[k].shape)
        at += size
    return views, flat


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
        # float32: NumPy's tanh is some sixty times faster on it than on float64 here, and
        # the forward passes are most of a step (`attune bench approach`, docs/approach.md).
        self.actor, actor = flattened(mlp(rng, n, inputs, settings.hidden, 2, NETWORK_DTYPE))
        self.critic, critic = flattened(mlp(rng, n, inputs, settings.hidden, 1, NETWORK_DTYPE))
        # Each network's weights are views of one (agents, weights) array, so an optimiser
        # step is a few whole-array operations rather than a few per weight matrix.
        self._flat = {id(self.actor): actor, id(self.critic): critic}
        self._square = {
            id(self.actor): np.zeros_like(actor),
            id(self.critic): np.zeros_like(critic),
        }
        self.std = np.asarray(settings.std, dtype=float)

    def features(self, obs: np.ndarray) -> np.ndarray:
        """Each state variable scaled to [-1, 1] by its bounds, for the tanh layer."""
        return (2.0 * (obs - self.low) / (self.high - self.low) - 1.0).astype(NETWORK_DTYPE)

    def mean_action(self, obs: np.ndarray, agents: slice | list[int] | None = None) -> np.ndarray:
        """The policy's mean for observations of shape (agents, batch, inputs)."""
        net = self.actor if agents is None else {k: v[agents] for k, v in self.actor.items()}
        return forward(net, self.features(obs))[0]

    def _rmsprop(self, net: dict, grads: dict, idx: np.ndarray) -> None:
        """RMSprop on the agents ``idx``, each gradient clipped to its own norm."""
        s = self.settings
        g = np.concatenate([grads[k].reshape(len(idx), -1) for k in ACTOR], axis=1)
        norm = np.sqrt((g * g).sum(axis=1))
        g *= np.minimum(1.0, s.max_grad_norm / (norm + 1e-6))[:, None]
        square, flat = self._square[id(net)], self._flat[id(net)]
        kept = square[idx] * s.rms_alpha + (1.0 - s.rms_alpha) * g * g
        square[idx] = kept
        flat[idx] -= s.learning_rate * g / (np.sqrt(kept) + s.rms_eps)

    def update(
        self,
        idx: np.ndarray,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        valid: np.ndarray,
        last_obs: np.ndarray,
        bootstrap: np.ndarray,
    ) -> None:
        """One A2C step for agents ``idx`` from their rollouts (len(idx), T, ...): eq. (13)."""
        s = self.settings
        critic = {k: v[idx] for k, v in self.critic.items()}
        actor = {k: v[idx] for k, v in self.actor.items()}
        x = self.features(obs)
        values, h_critic = forward(critic, x)
        last_value = forward(critic, self.features(last_obs[:, None, :]))[0][:, 0, 0]
        returns = np.empty_like(rewards)
        running = np.where(bootstrap, last_value, 0.0)
        for t in range(rewards.shape[1] - 1, -1, -1):
            running = np.where(valid[:, t], rewards[:, t] + s.gamma * running, running)
            returns[:, t] = running
        weight = valid / np.maximum(valid.sum(axis=1, keepdims=True), 1)
        advantage = ((returns - values[..., 0]) * weight).astype(NETWORK_DTYPE)
        # Critic: value_weight * mean (R - V)^2; actor: -mean(A log pi(u | x)).
        grad_v = (-2.0 * s.value_weight * advantage)[..., None]
        self._rmsprop(self.critic, backward(critic, x, h_critic, grad_v), idx)
        mean, h_actor = forward(actor, x)
        grad_mean = (-advantage[..., None] * (actions - mean) / self.std**2).astype(NETWORK_DTYPE)
        self._rmsprop(self.actor, backward(actor, x, h_actor, grad_mean), idx)


@dataclass(frozen=True)
class A2CResult:
    """Discounted returns and outcomes per episode and agent, training and validation."""

    train_returns: np.ndarray  # (episodes, agents)
    valid_returns: np.ndarray
    valid_outcomes: np.ndarray  # 1 success (C3), -1 failure (C1 or C2), 0 still going
    steps: int = 0  # environment steps the agents took, training and validation


def train(
    problem: str,
    approach: Approach,
    settings: A2CSettings,
    rng: np.random.Generator,
    on_progress: Callable[[int, int], None] | None = None,
) -> tuple[A2C, A2CResult]:
    """Sec. 5.2: each agent's episodes alternate a training phase and a validation phase.

    Every agent runs its own sequence: one whose episode ends starts its next phase at
    once instead of waiting for the slowest agent, so a tick steps every robot and the run
    lasts as long as the agent with the most steps. An agent updates its weights after
    every ``update_every`` of its training steps and at the end of a training episode, so
    its validation runs the weights its training ended with, as in the paper.
    """
    s, n = settings, settings.agents
    agents = A2C(problem, approach, s, rng)
    shape = (s.episodes, n)
    train_returns, valid_returns, valid_outcomes = np.empty(shape), np.empty(shape), np.empty(shape)
    inputs = len(agents.low)
    buffer_obs = np.zeros((n, s.update_every, inputs))
    buffer_actions = np.zeros((n, s.update_every, 2))
    buffer_rewards = np.zeros((n, s.update_every))
    filled = np.zeros(n, dtype=int)
    training = np.ones(n, dtype=bool)  # else validating
    episode = np.zeros(n, dtype=int)
    steps_in = np.zeros(n, dtype=int)
    returns, discount = np.zeros(n), np.ones(n)
    finished = np.zeros(n, dtype=bool)
    states = approach.start_states(n)
    all_rows, reported, taken = np.arange(n), 0, 0
    while not finished.all():
        obs = observe(problem, approach, states)
        mean = agents.mean_action(obs[:, None, :])[:, 0]
        actions = mean + agents.std * rng.standard_normal((n, 2))
        out = robot_step(problem, approach, states, actions)
        live = ~finished
        taken += int(live.sum())
        returns += discount * out.reward
        discount *= s.gamma
        steps_in += 1
        ended = live & (out.terminated | (steps_in >= s.steps))
        learning = all_rows[training & live]
        buffer_obs[learning, filled[learning]] = obs[learning]
        buffer_actions[learning, filled[learning]] = actions[learning]
        buffer_rewards[learning, filled[learning]] = out.reward[learning]
        filled[learning] += 1
        ready = all_rows[training & live & ((filled == s.update_every) | ended)]
        if ready.size:
            length = int(filled[ready].max())
            valid = np.arange(length)[None, :] < filled[ready][:, None]
            agents.update(
                ready,
                buffer_obs[ready, :length],
                buffer_actions[ready, :length],
                buffer_rewards[ready, :length],
                valid,
                observe(problem, approach, out.states[ready]),
                ~out.terminated[ready],
            )
            filled[ready] = 0
        states = out.states
        if ended.any():
            trained = all_rows[ended & training]
            train_returns[episode[trained], trained] = returns[trained]
            validated = all_rows[ended & ~training]
            valid_returns[episode[validated], validated] = returns[validated]
            failed = out.out_of_field | out.intruded
            outcome = np.where(failed, -1.0, np.where(out.terminated, 1.0, 0.0))
            valid_outcomes[episode[validated], validated] = outcome[validated]
            episode[validated] += 1
            finished[validated] = episode[validated] >= s.episodes
            training[ended] = ~training[ended]
            states = np.where(ended[:, None], approach.start_states(n), states)
            returns[ended], discount[ended], steps_in[ended] = 0.0, 1.0, 0
            done = int(episode.min())
            if on_progress and done > reported:
                reported = done
                on_progress(done, s.episodes)
    return agents, A2CResult(train_returns, valid_returns, valid_outcomes, taken)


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

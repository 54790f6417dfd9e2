"""Q-learning on the grid and A2C on the robot: the paper's results on small runs, by seed."""

import numpy as np
import pytest

from app.approach import a2c
from app.approach.grid import PING, TARGET, Grid
from app.approach.qlearning import QSettings, q_learning
from app.approach.robot import Approach

GRID = Grid()
SMALL = QSettings(agents=10, steps=5000)


def mean_ping_values(scenario, seed=1):
    result = q_learning(GRID, scenario, SMALL, np.random.default_rng(seed))
    return result, result.q[:, :, PING].mean(axis=0)


def test_under_s3_ping_is_valued_above_zero_only_in_the_target_region():
    # Sec. 5.1 and Fig. 7i: the issuer's distance answer confines PING's value to the target.
    result, ping = mean_ping_values("S3")
    target = GRID.regions == TARGET
    assert (ping[~target] <= 0).all()
    assert (ping[target] > 0).sum() >= 12  # of the 16 target cells
    assert result.successes.sum() > 0 and result.max_q.shape == (5000, 10)


def test_without_the_issuers_answer_s1_ping_is_valued_outside_the_target_too():
    # Fig. 7g: "states outside the target region have Q-values greater than zero".
    _, ping = mean_ping_values("S1")
    assert (ping[GRID.regions != TARGET] > 0).any()


def test_q_learning_is_deterministic_by_seed():
    a = q_learning(GRID, "S2", QSettings(agents=3, steps=300), np.random.default_rng(5))
    b = q_learning(GRID, "S2", QSettings(agents=3, steps=300), np.random.default_rng(5))
    c = q_learning(GRID, "S2", QSettings(agents=3, steps=300), np.random.default_rng(6))
    assert np.array_equal(a.q, b.q) and np.array_equal(a.max_q, b.max_q)
    assert not np.array_equal(a.q, c.q)


def test_the_largest_q_value_it_reports_is_the_tables():
    result = q_learning(GRID, "S2", QSettings(agents=4, steps=400), np.random.default_rng(2))
    assert np.array_equal(result.max_q[-1], result.q.reshape(4, -1).max(axis=1))


def test_bad_q_settings_are_refused():
    with pytest.raises(ValueError, match="epsilon"):
        QSettings(epsilon=1.5)
    with pytest.raises(ValueError, match="scenario"):
        q_learning(GRID, "S9", QSettings(agents=1, steps=1), np.random.default_rng(0))


def test_the_networks_are_the_papers():
    agents = a2c.A2C(
        "disagreement", Approach(), a2c.A2CSettings(agents=3), np.random.default_rng(0)
    )
    assert agents.actor["w1"].shape == (3, 5, 256) and agents.actor["w2"].shape == (3, 256, 2)
    assert agents.critic["w2"].shape == (3, 256, 1)
    limit = np.sqrt(6 / (5 + 256))  # Xavier uniform
    assert np.abs(agents.actor["w1"]).max() <= limit
    assert np.abs(agents.actor["w1"]).max() > 0.9 * limit


def test_backpropagation_matches_finite_differences():
    rng = np.random.default_rng(3)
    net = a2c.mlp(rng, 2, 4, 7, 2)
    net["b1"] = rng.normal(size=net["b1"].shape)
    x = rng.normal(size=(2, 5, 4))
    weights = rng.normal(size=(2, 5, 2))

    def loss(n):
        return float((a2c.forward(n, x)[0] * weights).sum())

    _, h = a2c.forward(net, x)
    grads = a2c.backward(net, x, h, weights)
    for key in ("w1", "b1", "w2", "b2"):
        index = (1, 0, 1)
        bumped = {k: v.copy() for k, v in net.items()}
        bumped[key][index] += 1e-6
        numeric = (loss(bumped) - loss(net)) / 1e-6
        assert grads[key][index] == pytest.approx(numeric, rel=1e-4, abs=1e-6)


def test_a2c_improves_on_a_short_run():
    # Sec. 5.2's curves rise; in a short run the agents first learn to stay on the field.
    settings = a2c.A2CSettings(agents=8, episodes=40, steps=50)
    _, result = a2c.train("uncomfortable", Approach(), settings, np.random.default_rng(1))
    returns = (result.train_returns + result.valid_returns) / 2
    assert returns[-10:].mean() > returns[:10].mean() + 4


def test_a2c_is_deterministic_by_seed():
    settings = a2c.A2CSettings(agents=2, episodes=2, steps=40)

    def run(seed):
        return a2c.train("disagreement", Approach(), settings, np.random.default_rng(seed))[1]

    a, b, c = run(4), run(4), run(5)
    assert np.array_equal(a.train_returns, b.train_returns)
    assert np.array_equal(a.valid_returns, b.valid_returns)
    assert not np.array_equal(a.train_returns, c.train_returns)


def test_rollouts_follow_the_mean_policy_from_many_starts():
    agents = a2c.A2C(
        "uncomfortable", Approach(), a2c.A2CSettings(agents=2), np.random.default_rng(0)
    )
    starts = Approach().start_states(3)
    starts[1, :2] = (50.0, 20.0)
    path, prob, outcome, length = a2c.rollouts(agents, 1, starts, steps=30)
    assert path.shape[1:] == (3, 2) and prob.shape == path.shape[:2]
    assert ((prob >= 0) & (prob <= 1)).all() and set(outcome) <= {-1.0, 0.0, 1.0}
    assert np.array_equal(path[0], starts[:, :2])
    assert ((length >= 1) & (length <= 30)).all() and (length[outcome == 0] == 30).all()

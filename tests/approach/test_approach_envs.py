"""The three environments: the checker, hand-computed dynamics, every reward and termination."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import app.approach
import app.approach.envs
from app.approach import grid as g

ISSUER_NORM = math.hypot(110, 110)


@pytest.mark.parametrize("env_id", sorted(app.approach.ENVIRONMENTS))
def test_every_environment_passes_the_gymnasium_checker(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == 1000


@pytest.mark.parametrize("scenario", g.SCENARIOS)
def test_the_grid_passes_the_checker_in_every_scenario(scenario):
    check_env(gym.make("attune/ProxemicGrid-v0", scenario=scenario).unwrapped)


def grid_env(scenario="S3", cell=None, pings=0):
    env = gym.make("attune/ProxemicGrid-v0", scenario=scenario).unwrapped
    env.reset(seed=0)
    if cell is not None:
        env._state = env.grid.index(np.array([cell]))
        env._pings = np.array([pings])
    return env


def test_the_grid_is_the_papers():
    env = grid_env()
    obs, info = env.reset(seed=0)
    assert obs == 0 and info["cell"] == (0, 0)
    assert env.observation_space.n == 120 and env.action_space.n == 5
    regions = env.grid.ring(env.grid.cells())
    assert (regions == "issuer").sum() == 1 and env.grid.ring(np.array([(6, 8)]))[0] == "issuer"
    assert (regions == "uncomfortable").sum() == 8
    assert (regions == "target").sum() == 16


def test_moves_and_walls():
    env = grid_env(cell=(3, 3))
    obs, reward, terminated, truncated, info = env.step(g.DOWN)
    assert info["cell"] == (4, 3) and obs == 4 * 12 + 3
    assert reward == pytest.approx(-0.1) and not terminated and not truncated
    assert env.step(g.RIGHT)[4]["cell"] == (4, 4)
    assert env.step(g.UP)[4]["cell"] == (3, 4)
    assert env.step(g.LEFT)[4]["cell"] == (3, 3)
    env = grid_env(cell=(0, 0))
    assert env.step(g.UP)[4]["cell"] == (0, 0)
    assert env.step(g.LEFT)[4]["cell"] == (0, 0)
    env = grid_env(cell=(9, 11))
    assert env.step(g.DOWN)[4]["cell"] == (9, 11)
    assert env.step(g.RIGHT)[4]["cell"] == (9, 11)


def test_reaching_the_issuer_ends_badly_c1():
    _, reward, terminated, _, info = grid_env(cell=(5, 8)).step(g.DOWN)
    assert info["region"] == "issuer" and reward == -1.0 and terminated


def test_the_uncomfortable_region_costs_more_than_a_step():
    _, reward, terminated, _, info = grid_env(cell=(4, 8)).step(g.DOWN)
    assert info["region"] == "uncomfortable" and reward == pytest.approx(-0.8)
    assert not terminated


def test_a_ping_outside_the_target_region_and_the_fifth_one_c2():
    env = grid_env("S1", cell=(0, 0))
    for count in range(1, 5):
        _, reward, terminated, _, info = env.step(g.PING)
        assert reward == pytest.approx(-0.4) and not terminated
        assert info["pings_outside"] == count
    _, reward, terminated, _, _ = env.step(g.PING)
    assert reward == -1.0 and terminated


def test_a_ping_in_the_target_region_ends_well_c3():
    _, reward, terminated, _, info = grid_env("S1", cell=(4, 6)).step(g.PING)
    assert info["region"] == "target" and reward == 1.0 and terminated


def test_scenario_s3_adds_the_normalised_l1_distance_to_every_ping():
    # d1((4, 6), (6, 8)) = 4; d1((0, 0), (6, 8)) = 14.
    _, reward, _, _, _ = grid_env("S3", cell=(4, 6)).step(g.PING)
    assert reward == pytest.approx(1.0 - 4 / 14)
    _, reward, _, _, _ = grid_env("S3", cell=(0, 0)).step(g.PING)
    assert reward == pytest.approx(-0.4 - 1.0)
    # Moving is not a PING: the issuer says nothing.
    assert grid_env("S3", cell=(0, 0)).step(g.RIGHT)[1] == pytest.approx(-0.1)


def test_scenario_s2_answers_at_random_in_minus_one_one_and_is_seeded():
    def rewards(seed):
        env = gym.make("attune/ProxemicGrid-v0", scenario="S2").unwrapped
        env.reset(seed=seed)
        out = []
        for _ in range(50):
            env._state = env.grid.index(np.array([(4, 6)]))
            out.append(env.step(g.PING)[1] - 1.0)
        return np.array(out)

    a, b, c = rewards(1), rewards(1), rewards(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert (a > -1).all() and (a < 1).all() and a.std() > 0.3


def test_the_grid_is_truncated_after_1000_steps():
    env = gym.make("attune/ProxemicGrid-v0")
    env.reset(seed=0)
    for step in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(g.LEFT)
        assert not terminated and truncated == (step == 1000)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="scenario"):
        gym.make("attune/ProxemicGrid-v0", scenario="S4")
    with pytest.raises(ValueError, match="radius"):
        gym.make("attune/RobotApproach-v0", uncomfortable_radius=30)
    with pytest.raises(ValueError, match="action"):
        grid_env().step(7)


def robot(env_id="attune/RobotApproach-v0", position=None, heading=None, **kw):
    env = gym.make(env_id, **kw).unwrapped
    options = {}
    if position is not None:
        options["position"] = position
    if heading is not None:
        options["heading"] = heading
    obs, _ = env.reset(seed=0, options=options)
    return env, obs


def test_the_robot_starts_at_one_one():
    env, obs = robot()
    assert obs.tolist() == [1.0, 1.0, math.pi / 2, 0.0]
    assert env.observation_space.shape == (4,) and env.action_space.shape == (2,)
    _, obs = robot("attune/RobotApproachDisagreement-v0")
    assert obs.tolist() == [1.0, 1.0, math.pi / 2, 0.0, 0.0]


def test_ship_steering_against_three_hand_computed_euler_steps():
    env, _ = robot()
    obs, reward, terminated, _, _ = env.step([1.0, -1.0])  # full turn left, no PING
    w = math.pi / 12
    rate1 = w * 0.04
    rate2 = rate1 + (w - rate1) * 0.04
    heading3 = math.pi / 2 + rate1 * 0.2 + rate2 * 0.2
    rate3 = rate2 + (w - rate2) * 0.04
    heading2 = math.pi / 2 + rate1 * 0.2
    x = 1 + 0.6 * math.cos(heading2)
    y = 1 + 0.6 + 0.6 + 0.6 * math.sin(heading2)
    assert obs == pytest.approx([x, y, heading3, rate3], abs=1e-12)
    assert reward == -1.0 and not terminated


def test_turning_rates_beyond_the_limit_are_clipped_and_headings_wrap():
    a, _ = robot(heading=math.pi - 1e-3)
    b, _ = robot(heading=math.pi - 1e-3)
    a.step([5.0, -1.0])
    b.step([1.0, -1.0])
    assert np.array_equal(a._states, b._states)
    for _ in range(30):
        obs = a.step([1.0, -1.0])[0]
    assert -math.pi <= obs[2] < math.pi


def test_leaving_the_field_ends_badly_c1():
    env, _ = robot(heading=math.pi)  # west from x = 1: out in the second Euler step
    obs, reward, terminated, _, info = env.step([0.0, -1.0])
    assert reward == -100.0 and terminated and info["out_of_field"]
    assert obs[:2] == pytest.approx([0.0, 1.0])


def test_entering_the_uncomfortable_region_ends_badly_c2():
    env, _ = robot(position=(120.5, 110.0), heading=math.pi)
    obs, reward, terminated, _, info = env.step([0.0, -1.0])
    assert reward == -100.0 and terminated and info["intruded"]
    assert obs[0] == pytest.approx(119.9)  # stopped at the first Euler step inside


def test_a_robot_ping_in_the_target_region_ends_well_c3():
    env, before = robot(position=(125.0, 110.0), heading=0.0)
    obs, reward, terminated, _, info = env.step([0.3, 2.0])
    assert reward == 0.0 and terminated and info["signalled"]
    assert np.array_equal(obs, before)  # the robot pings where it stands


def test_a_ping_outside_the_target_region_costs_4k():
    env, _ = robot()
    _, reward, terminated, _, _ = env.step([0.0, 0.5])
    assert reward == pytest.approx(-4 * math.hypot(109, 109) / ISSUER_NORM)
    assert not terminated


def test_the_disagreement_area_is_in_the_state_and_costs_50_a_step():
    env, obs = robot("attune/RobotApproachDisagreement-v0", position=(125.0, 110.0), heading=0.0)
    assert obs[4] == 1.0
    obs, reward, terminated, _, _ = env.step([0.0, -1.0])
    assert obs[4] == 1.0 and reward == -50.0 and not terminated
    env, obs = robot("attune/RobotApproachDisagreement-v0", position=(135.0, 110.0), heading=0.0)
    obs, reward, _, _, _ = env.step([0.0, -1.0])
    assert obs[4] == 0.0 and reward == -1.0


def test_stopping_is_worth_minus_rho_d_eq_18_19():
    env, before = robot("attune/RobotApproachDisagreement-v0")
    obs, reward, terminated, _, info = env.step([0.0, 1.0])
    d = math.hypot(109, 109)
    assert reward == pytest.approx(-100 * (d - 20) / ISSUER_NORM) and terminated
    assert np.array_equal(obs, before) and info["signalled"]
    # Inside the area K = 1/r_d by default: a stop is worth at most one no-stop step ...
    env, _ = robot("attune/RobotApproachDisagreement-v0", position=(125.0, 110.0))
    assert env.step([0.0, 1.0])[1] == pytest.approx(-100 / 20 * (15 - 20))
    # ... and eq. (19) as printed, K = r_d, is the option.
    env, _ = robot("attune/RobotApproachDisagreement-v0", position=(125.0, 110.0), inside_k="r_d")
    assert env.step([0.0, 1.0])[1] == pytest.approx(-100 * 20 * (15 - 20))


def test_the_stop_region_and_the_field_edge_end_the_disagreement_episode_badly():
    env, _ = robot("attune/RobotApproachDisagreement-v0", position=(120.5, 110.0), heading=math.pi)
    _, reward, terminated, _, info = env.step([0.0, -1.0])
    assert reward == -100.0 and terminated and info["intruded"]
    env, _ = robot("attune/RobotApproachDisagreement-v0", heading=math.pi)
    _, reward, terminated, _, info = env.step([0.0, -1.0])
    assert reward == -100.0 and terminated and info["out_of_field"]

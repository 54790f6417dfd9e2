"""The engine: windows, the gate and its fatigue allowance, honest rewards, state round trips."""

import json
import math

import pytest

from app.adaptation.engine import Engine
from app.adaptation.errors import AdaptationError
from app.adaptation.gate import MAX_ALLOWANCE, FatigueTrend, Gate
from app.adaptation.rng import generator
from app.adaptation.tapus import TAPUS_EXP1

SPACE = TAPUS_EXP1.space("extrovert")


def engine(learner="pgrl", gate=None, seed=0, **options):
    return Engine.create(
        SPACE, learner, generator(seed), window_seconds=30, gate=gate or Gate(mode="off"), **options
    )


def close(e, index, exercises, length=30.0):
    start = index * 30.0
    return e.close_window(exercises=exercises, start=start, end=start + length)


def test_a_fixed_gate_holds_the_behaviour_that_works_and_says_so():
    e = engine(gate=Gate(mode="fixed", threshold=20.0))
    first = e.behaviour
    out = close(e, 0, 12)  # 24 per minute: above the threshold
    assert out.trial and out.rate == 24.0
    assert not out.adapting
    assert out.gate_message.startswith("holding the current behaviour")
    assert "threshold 20.0" in out.gate_message
    told = e.learner.windows_told
    assert e.behaviour == first and not e.trial
    out = close(e, 1, 11)  # 22 per minute, two-window mean 23: still holding
    assert not out.trial and e.learner.windows_told == told
    out = close(e, 2, 3)  # mean of 22 and 6 per minute is 14: adapt again
    assert out.adapting and e.trial


def test_auto_gate_learns_the_patients_best_first():
    gate = Gate(mode="auto", fraction=0.9, warmup=3)
    e = engine(gate=gate)
    for i, count in enumerate((10, 12, 14)):
        out = close(e, i, count)
    # best two-window mean so far: (24 + 28) / 2 = 26 per minute; threshold 0.9 * 26
    assert out.threshold == pytest.approx(23.4)
    assert not out.adapting  # 26 >= 23.4


def test_a_window_cut_short_is_recorded_but_not_judged():
    e = engine()
    trial = e.behaviour
    out = close(e, 0, 2, length=10.0)
    assert not out.told and e.learner.windows_told == 0
    assert e.behaviour == trial  # the same trial runs again


def test_an_empty_window_is_a_zero_not_a_gap():
    e = engine()
    out = close(e, 0, 0)
    assert out.told and out.rate == 0.0 and out.reward == 0.0
    assert e.learner.windows_told == 1


def test_bad_windows_are_refused_and_change_nothing():
    e = engine()
    assert SPACE.check(e.behaviour)  # opens the first window
    before = json.dumps(e.to_json())
    with pytest.raises(AdaptationError, match="whole number"):
        e.close_window(exercises=-1, start=0, end=30)
    with pytest.raises(AdaptationError, match="end after it starts"):
        e.close_window(exercises=3, start=30, end=30)
    with pytest.raises(AdaptationError, match="whole number"):
        e.close_window(exercises=2.5, start=0, end=30)
    assert json.dumps(e.to_json()) == before


def test_fatigue_trend_recovers_a_mild_decay_and_bounds_a_steep_one():
    trend = FatigueTrend()
    for minute in range(15):
        trend.observe(minute + 0.25, 20 * math.exp(-0.04 * (minute + 0.25)), 0.5)
    assert trend.slope == pytest.approx(-0.04, abs=0.002)
    steep = FatigueTrend()
    for minute in range(15):
        steep.observe(minute + 0.25, 20 * math.exp(-0.5 * (minute + 0.25)), 0.5)
    assert steep.slope == -0.05  # never believed steeper than MAX_FATIGUE_PER_MIN


def test_fatigue_trend_never_rewards_speeding_up():
    trend = FatigueTrend()
    for minute in range(10):
        trend.observe(minute, 10 + minute, 0.5)
    assert trend.slope == 0.0


@pytest.mark.parametrize("learner", ["pgrl", "thompson"])
def test_sparse_and_empty_windows_get_the_reward_that_was_counted(learner):
    # The window counts of the issue: 10, 6, 0 and 1 exercise, then more sparse windows.
    e = engine(learner, gate=Gate(mode="auto", warmup=2))
    for i, count in enumerate((10, 6, 0, 1, 0, 1, 0, 0, 1, 0)):
        out = close(e, i, count)
        assert out.reward == count  # a full window's reward is its count
        assert out.rate == out.adjusted_rate == count * 2.0  # per minute, as counted
        # The gate speaks of counted rates; its fatigue allowance is labelled and bounded.
        if out.threshold is not None:
            assert "exercises/min counted" in out.gate_message
            assert out.threshold >= (1 - MAX_ALLOWANCE) * 0.9 * e.gate.best
            if "for fatigue" in out.gate_message:
                assert out.threshold < 0.9 * e.gate.best


def test_a_short_window_reward_is_bounded_by_twice_its_count():
    e = engine()
    out = close(e, 0, 3, length=15.0)  # half a window: the shortest a learner is told
    assert out.told and out.reward == 6.0


def test_the_fixed_threshold_is_lowered_for_fatigue_and_says_by_how_much():
    gate = Gate(mode="fixed", threshold=20.0)
    for minute in range(12):
        gate.observe(24 * math.exp(-0.03 * minute), minute * 60.0, minute * 60.0 + 30)
    assert 20 * (1 - MAX_ALLOWANCE) <= gate.current_threshold() < 20.0
    assert "lowered" in gate.explain() and "% for fatigue" in gate.explain()


@pytest.mark.parametrize("learner", ["pgrl", "thompson", "random", "fixed"])
def test_state_round_trip_at_every_window_continues_identically(learner):
    noise = generator(99)
    counts = [int(noise.poisson(8)) for _ in range(24)]
    straight = engine(learner, gate=Gate(mode="auto"), seed=4)
    resumed = engine(learner, gate=Gate(mode="auto"), seed=4)
    for i, count in enumerate(counts):
        expected = close(straight, i, count)
        if i % 2:
            assert resumed.behaviour  # a window already open when the state is saved
        resumed = Engine.from_json(json.loads(json.dumps(resumed.to_json())))
        assert close(resumed, i, count) == expected
    assert resumed.to_json() == straight.to_json()


def test_invalid_settings_are_named():
    with pytest.raises(AdaptationError, match="window length"):
        Engine.create(SPACE, "pgrl", generator(0), window_seconds=0)
    with pytest.raises(AdaptationError, match="threshold"):
        Gate(mode="fixed")
    with pytest.raises(AdaptationError, match="gate mode"):
        Gate(mode="sometimes")
    with pytest.raises(AdaptationError, match="unknown learner 'sarsa'"):
        Engine.create(SPACE, "sarsa", generator(0), window_seconds=30)

"""The mitsunaga-proxemics protocol carries the paper's Table I, Fig. 3(b) and schedule."""

import itertools

import numpy as np
import pytest

from app.adaptation.checks import check_learner, check_protocol
from app.adaptation.errors import AdaptationError
from app.adaptation.learners.pgrl import PGRL
from app.adaptation.mitsunaga import (
    HALL_ZONES,
    INTERACTIONS,
    MITSUNAGA_PROXEMICS,
    active_parameters,
    gaze_cycles,
    interaction_at,
    interaction_schedule,
    learned_values,
)
from app.adaptation.rng import generator

TABLE_I = {
    "intimate_distance": (0.50, 0.15),
    "personal_distance": (0.80, 0.15),
    "social_distance": (1.0, 0.15),
    "gaze_meeting_ratio": (0.7, 0.1),
    "waiting_time": (0.17, 0.3),
    "motion_speed": (1.0, 0.1),
}


def test_table_i_initial_values_and_steps_inside_the_bounds():
    space = MITSUNAGA_PROXEMICS.space("introvert")
    assert space.names == tuple(TABLE_I)
    for p in space.parameters:
        assert (p.initial, p.step) == TABLE_I[p.name]
        assert p.low <= p.initial <= p.high
    assert MITSUNAGA_PROXEMICS.space("extrovert") == space  # no personality split
    # The paper's initial intimate and social distances lie outside their own Hall zones.
    assert not HALL_ZONES["intimate"][0] <= space["intimate_distance"].initial <= 0.45
    assert space["social_distance"].initial < HALL_ZONES["social"][0]
    assert MITSUNAGA_PROXEMICS.window_seconds == 10 and MITSUNAGA_PROXEMICS.session_minutes == 30
    assert MITSUNAGA_PROXEMICS.learner_defaults["pgrl"]["perturbations"] == 10


def test_fig_3b_ten_behaviours_and_their_distance_classes():
    classes = {i.key: i.distance_class for i in INTERACTIONS}
    assert classes == {
        "hug": "intimate",
        "ask_for_touch": "personal",
        "handshake": "personal",
        "rock_paper_scissors": "social",
        "exercise": "social",
        "pointing_game": "social",
        "monologue": "social",
        "ask_where_from": "personal",
        "ask_if_cute": "personal",
        "just_looking": "social",
    }
    # (a)-(g) wait for the person: waiting time applies to them only.
    assert [i.human_moves for i in INTERACTIONS] == [True] * 7 + [False] * 3
    hug = INTERACTIONS[0]
    assert active_parameters(hug) == (
        "intimate_distance",
        "gaze_meeting_ratio",
        "waiting_time",
        "motion_speed",
    )
    assert "waiting_time" not in active_parameters(INTERACTIONS[-1])


def test_the_schedule_is_random_never_repeats_and_replays_from_the_seed():
    schedule = interaction_schedule(3, 2000)
    keys = [i.key for i in schedule]
    assert all(a != b for a, b in itertools.pairwise(keys))
    counts = {k: keys.count(k) for k in set(keys)}
    assert set(counts) == {i.key for i in INTERACTIONS}
    assert min(counts.values()) > 2000 / 10 * 0.7  # no behaviour starved
    assert [i.key for i in interaction_schedule(3, 50)] == keys[:50]
    assert interaction_at(3, 17) == schedule[17]
    assert [i.key for i in interaction_schedule(4, 50)] != keys[:50]
    with pytest.raises(AdaptationError):
        interaction_schedule(1, -1)


def test_gaze_cycles_meet_the_gaze_for_the_ratio_of_each_cycle():
    rng = generator(1)
    spans = gaze_cycles(0.7, 3600.0, rng)
    assert spans[0][0] == 0.0 and spans[-1][1] == pytest.approx(3600.0)
    meeting = sum(e - s for s, e, m in spans if m)
    assert meeting / 3600.0 == pytest.approx(0.7, abs=0.02)
    starts = [s for s, _, m in spans if m]
    assert 3600.0 / len(starts) == pytest.approx(5.0, rel=0.1)  # 5 s cycles on average
    assert all(e - s <= 10.0 for s, e, _ in spans)
    assert sum(e - s for s, e, m in gaze_cycles(0.0, 60.0, rng) if m) == 0.0
    with pytest.raises(AdaptationError):
        gaze_cycles(1.5, 10.0, rng)


def test_the_learned_value_is_the_time_weighted_mean_of_the_last_quarter():
    trace = [(0.0, {"x": 1.0}), (60.0, {"x": 2.0}), (75.0, {"x": 4.0})]
    # The last quarter of 100 s is 75-100: x = 4 only.
    assert learned_values(trace, 100.0) == {"x": 4.0}
    # Of 80 s it is 60-80: 15 s at 2 and 5 s at 4.
    assert learned_values(trace, 80.0) == {"x": pytest.approx((15 * 2 + 5 * 4) / 20)}
    with pytest.raises(AdaptationError):
        learned_values([], 10.0)


def test_pgrl_with_t_10_updates_after_ten_behaviours():
    from app.adaptation.learners import make_learner

    space = MITSUNAGA_PROXEMICS.space("introvert")
    learner = make_learner("pgrl", space, generator(2), perturbations=10, eta=1.0)
    records = []
    for k in range(20):
        learner.ask()
        records.append(learner.tell(float(k)))
    assert [r is not None for r in records] == ([False] * 9 + [True]) * 2
    assert np.isfinite(records[-1]["policy_after"]).all()


def test_the_protocol_is_sound_and_its_pgrl_keeps_the_learner_contract():
    assert check_protocol(MITSUNAGA_PROXEMICS) == "mitsunaga-proxemics"
    # T = 10 trials per iteration: 24 windows (six held) hold an iteration's update.
    options = MITSUNAGA_PROXEMICS.learner_defaults["pgrl"]
    check_learner(PGRL, MITSUNAGA_PROXEMICS.space("extrovert"), options=options, windows=24)

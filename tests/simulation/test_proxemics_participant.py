"""The simulated participant of Mitsunaga 2008: reactions, its pose stream, the cohort file."""

import json

import numpy as np
import pytest

from app.adaptation.errors import AdaptationError
from app.adaptation.mitsunaga import BY_KEY, SPACE
from app.adaptation.pose import BehaviourScore, check, downsample
from app.adaptation.rng import generator
from app.simulation.proxemics_participant import (
    Participant,
    builtin_cohort,
    cohort_to_json,
    load_cohort,
    react,
)

T0 = 1_741_000_000.0


def subject(**changes) -> Participant:
    _, cohort = builtin_cohort()
    return Participant(**{**cohort[0].__dict__, **changes})


def reaction(participant, seed=1, **behaviour):
    values = {**participant.preferred, **behaviour}
    return react(
        participant, values, BY_KEY["handshake"], start=T0, seconds=10.0,
        position=(0.0, 0.0), robot_from=None, rng=generator(seed),
    )  # fmt: skip


def scored(r, hz=60.0) -> BehaviourScore:
    samples = r.frames(hz)
    checked = check(samples, None)
    assert checked.rejected == []  # the simulated stream is clean
    score, before = BehaviourScore(), None
    for point in downsample(checked.accepted, None):
        score.add(point, before)
        before = point
    return score


def mean_step(participant, runs=40, **behaviour):
    return float(np.mean([reaction(participant, k, **behaviour).step_mm for k in range(runs)]))


def test_too_close_steps_back_and_the_reaction_flattens_far_away():
    p = subject()
    low = p.acceptable["personal_distance"][0]
    assert mean_step(p, personal_distance=p.preferred["personal_distance"]) == pytest.approx(
        0.0, abs=15.0
    )
    near, nearer = low - 0.05, SPACE["personal_distance"].low
    assert mean_step(p, personal_distance=near) > 60.0
    # Discomfort saturates: far beyond, hardly more than beyond.
    far = p.discomfort(SPACE, "personal_distance", p.preferred["personal_distance"] + 0.9)
    farther = p.discomfort(SPACE, "personal_distance", p.preferred["personal_distance"] + 1.2)
    assert 0.8 < far <= farther < 1.0 and farther - far < 0.1
    assert mean_step(p, personal_distance=nearer) >= mean_step(p, personal_distance=near)


def test_staring_makes_the_person_look_away_unless_they_do_not_respond():
    p = subject()
    stared = p.acceptable["gaze_meeting_ratio"][1] + 0.3
    calm = np.mean([scored(reaction(p, k), hz=5).gaze_fraction for k in range(10)])
    averted = np.mean(
        [scored(reaction(p, k, gaze_meeting_ratio=stared), hz=5).gaze_fraction for k in range(10)]
    )
    assert averted < calm - 0.15
    stone = subject(responsive=False)
    same = np.mean(
        [
            scored(reaction(stone, k, gaze_meeting_ratio=stared), hz=5).gaze_fraction
            for k in range(10)
        ]
    )
    assert same == pytest.approx(calm, abs=0.05)


def test_fast_motions_lower_the_gaze_except_for_a_watcher():
    fast = SPACE["motion_speed"].high
    p, watcher = subject(), subject(watches_fast_motion=True)

    def gaze(who):
        return np.mean(
            [scored(reaction(who, k, motion_speed=fast), hz=5).gaze_fraction for k in range(10)]
        )

    assert gaze(watcher) > gaze(p) + 0.2


def test_the_60_hz_stream_scores_as_the_5_hz_one():
    r = reaction(subject(), personal_distance=0.4)
    sixty, five = scored(r, 60.0), scored(r, 5.0)
    assert sixty.points == five.points == 50
    assert sixty.movement_mm == pytest.approx(five.movement_mm)
    assert sixty.gaze_fraction == five.gaze_fraction


def test_the_cohort_has_twelve_subjects_and_files_round_trip(tmp_path):
    name, cohort = builtin_cohort()
    assert name == "mitsunaga2008" and len(cohort) == 12
    assert sum(p.watches_fast_motion for p in cohort) == 1
    for p in cohort:
        for parameter in SPACE.parameters:
            low, high = p.acceptable[parameter.name]
            assert parameter.low <= low <= p.preferred[parameter.name] <= high <= parameter.high
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cohort_to_json("mine", cohort[:2])))
    assert load_cohort(path) == ("mine", cohort[:2])
    bad = cohort_to_json("bad", cohort[:1])
    bad["participants"][0]["preferred"]["social_distance"] = 9.0
    path.write_text(json.dumps(bad))
    with pytest.raises(AdaptationError, match="outside their acceptable interval"):
        load_cohort(path)
    path.write_text("{")
    with pytest.raises(AdaptationError, match="not JSON"):
        load_cohort(path)

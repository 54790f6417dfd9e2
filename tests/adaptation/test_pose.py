"""Mitsunaga 2008's reward from hand-built pose streams: downsampling, gaze cone, bad samples."""

import math

import pytest

from app.adaptation.pose import (
    BehaviourScore,
    Pose,
    Sample,
    check,
    downsample,
    gazing,
    reward,
)

T0 = 1_741_000_000.0  # an epoch time, as the device sends them
ROBOT = Pose(1000.0, 0.0, math.pi)  # 1 m in front of the person, facing them


def stream(seconds: float, human, hz: float = 60.0) -> list[Sample]:
    """Frames at ``hz`` for ``seconds``; ``human(t)`` gives the person's pose at t."""
    return [Sample(T0 + k / hz, human(k / hz), ROBOT) for k in range(round(seconds * hz))]


def score(samples: list[Sample]) -> BehaviourScore:
    result, before = BehaviourScore(), None
    for point in downsample(check(samples, None).accepted, None):
        result.add(point, before)
        before = point
    return result


def test_a_person_who_stands_still_and_stares_scores_500():
    s = score(stream(10.0, lambda t: Pose(0.0, 0.0, 0.0)))
    assert s.points == 50  # 600 frames at 60 Hz, kept at 5 Hz
    assert s.movement_mm == 0.0 and s.gaze_fraction == 1.0
    assert s.reward() == 500.0
    assert s.covers(10.0)


def test_a_person_who_walks_one_metre_back_loses_200():
    # Backwards at 0.1 m/s, still facing the robot: 1 m in the 10 s behaviour.
    s = score(stream(10.0, lambda t: Pose(-100.0 * t, 0.0, 0.0)))
    assert s.movement_mm == pytest.approx(1000.0 * 49 / 50)  # 49 steps between 50 points
    assert s.gaze_fraction == 1.0
    assert s.reward() == pytest.approx(-0.2 * s.movement_mm + 500.0)
    # Looking away half the time halves the gaze term.
    half = score(stream(10.0, lambda t: Pose(0.0, 0.0, 0.0 if t < 5 else math.pi / 2)))
    assert half.gaze_fraction == 0.5 and half.reward() == 250.0


def test_downsampling_keeps_the_first_frame_of_each_200_ms_step_across_batches():
    frames = stream(2.0, lambda t: Pose(0.0, 0.0, 0.0))
    first, second = frames[:30], frames[30:]  # the cut is inside a step (0.5 s)
    kept = downsample(first, None)
    assert [round(p.t - T0, 3) for p in kept] == [0.0, 0.2, 0.4]
    more = downsample(second, kept[-1])
    assert [round(p.t - T0, 3) for p in more] == [0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8]
    assert len(downsample(frames, None)) == 10


@pytest.mark.parametrize(
    ("degrees", "looks"), [(0, True), (10, True), (-10, True), (10.01, False), (-10.5, False)]
)
def test_the_gaze_cone_is_ten_degrees_either_side(degrees, looks):
    person = Pose(0.0, 0.0, math.radians(degrees))
    assert gazing(Sample(T0, person, ROBOT)) is looks


def test_the_cone_wraps_around_the_half_turn():
    # The robot behind the person's x axis: toward it is +/-pi; headings either side look.
    behind = Pose(-1000.0, 0.0, 0.0)
    for heading in (math.pi - 0.1, -math.pi + 0.1):
        assert gazing(Sample(T0, Pose(0.0, 0.0, heading), behind))
    assert not gazing(Sample(T0, Pose(0.0, 0.0, math.pi / 2), behind))


def test_bad_samples_are_refused_with_the_reason_and_the_rest_kept():
    still = Pose(0.0, 0.0, 0.0)
    samples = [
        Sample(T0, still, ROBOT),
        Sample(T0 + 0.1, Pose(float("nan"), 0.0, 0.0), ROBOT),
        Sample(T0 + 0.1, still, ROBOT),
        Sample(T0 + 0.1, still, ROBOT),  # the same time again
        Sample(T0 + 0.05, still, ROBOT),  # before the last kept
        Sample(T0 + 0.2, Pose(2000.0, 0.0, 0.0), ROBOT),  # 2 m in 0.1 s
        Sample(T0 + 1.5, Pose(100.0, 0.0, 0.0), ROBOT),  # after a gap, a walkable 0.1 m
        Sample(T0 + 1.6, Pose(100.0, 0.0, 0.0), Pose(1e9, 0.0, 0.0)),
    ]
    checked = check(samples, None)
    assert [s.t - T0 for s in checked.accepted] == pytest.approx([0.0, 0.1, 1.5])
    reasons = {r["index"]: r["reason"] for r in checked.rejected}
    assert set(reasons) == {1, 3, 4, 5, 7}
    assert "human.x is not a finite number" in reasons[1]
    assert reasons[3].startswith("duplicated time")
    assert reasons[4].startswith("out of order")
    assert reasons[5].startswith("impossible jump: the human moved 2000 mm")
    assert "from the capture origin" in reasons[7]
    assert [f["index"] for f in checked.flagged] == [6]
    assert checked.flagged[0]["reason"].startswith("gap: no sample for 1.40 s")


def test_the_journal_equation():
    assert reward(0.0, 1.0) == 500.0
    assert reward(1000.0, 0.0) == -200.0
    assert reward(500.0, 0.4) == pytest.approx(100.0)

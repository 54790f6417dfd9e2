"""The counting rule, reading by reading: stable increases count whole pencils, nothing else."""

from decimal import Decimal

import pytest

from app.devices.scale.counter import CounterSettings, ExerciseCounter
from app.devices.scale.scout_pro import Reading


def reading(grams: float, *, stable: bool = True, unit: str = "g") -> Reading:
    return Reading(Decimal(f"{grams:.2f}"), unit, stable)


class Feeder:
    """Feeds a counter readings at 0.1 s apart and keeps what it decided."""

    def __init__(self, **settings) -> None:
        self.counter = ExerciseCounter(CounterSettings(**{"hold_seconds": 0.0, **settings}))
        self.now = 0.0
        self.decisions = []

    def feed(self, grams: float, times: int = 3, **kw) -> list:
        out = []
        for _ in range(times):
            self.now += 0.1
            d = self.counter.feed(reading(grams, **kw), self.now)
            if d is not None:
                out.append(d)
        self.decisions += out
        return out

    @property
    def total(self) -> int:
        return sum(d.counted for d in self.decisions)


def test_the_first_settled_weight_is_the_baseline_and_each_pencil_counts():
    f = Feeder()
    assert [d.kind for d in f.feed(31.0)] == ["baseline"]  # 5 pencils already in: not counted
    assert [d.kind for d in f.feed(37.2)] == ["counted"]
    f.feed(49.6)  # two at once
    assert f.total == 3
    assert f.decisions[-1].pencils == 2
    assert f.counter.baseline == pytest.approx(49.6)


def test_debounce_needs_n_consecutive_stable_readings_in_a_band():
    f = Feeder(stable_readings=3)
    f.feed(0.0)
    assert f.feed(6.2, times=2) == []  # two readings are not enough
    assert f.feed(0.0, times=1) == []  # back to the old weight: the run starts again
    assert f.feed(6.2, times=2) == []
    assert f.feed(6.2, times=1)[0].kind == "counted"
    assert f.feed(6.2, times=10) == []  # a run settles once
    assert f.total == 1


def test_debounce_needs_the_hold_time_too():
    counter = ExerciseCounter(CounterSettings(stable_readings=2, hold_seconds=1.0))
    assert counter.feed(reading(0.0), 0.0) is None
    assert counter.feed(reading(0.0), 0.5) is None
    assert counter.feed(reading(0.0), 1.0).kind == "baseline"


def test_unstable_readings_never_count_and_break_the_run():
    f = Feeder()
    f.feed(0.0)
    for grams in (3.0, 9.0, 14.0, 5.0, 6.2):
        assert f.feed(grams, times=5, stable=False) == []
    f.feed(6.2, times=2)
    f.feed(6.2, times=1, stable=False)
    assert f.total == 0
    f.feed(6.2)
    assert f.total == 1


def test_noise_under_half_a_pencil_counts_nothing_but_is_followed():
    f = Feeder()
    f.feed(10.0)
    assert [d.kind for d in f.feed(12.9)] == ["noise"]  # +2.9 g < 3.1 g
    assert [d.kind for d in f.feed(10.2)] == ["noise"]
    assert f.counter.baseline == pytest.approx(10.2)
    f.feed(16.3)
    assert f.total == 1


def test_slow_drift_never_adds_up_to_a_pencil():
    f = Feeder()
    grams = 0.0
    for _ in range(40):
        grams += 0.7  # well past a pencil in all, but each step is noise
        f.feed(grams)
    assert f.total == 0


def test_tare_and_removals_re_baseline_and_pencils_put_back_count_again():
    f = Feeder()
    f.feed(0.0)
    f.feed(18.6)  # 3
    assert [d.kind for d in f.feed(0.0)] == ["tare"]  # tare (or bin emptied)
    f.feed(6.2)  # 1
    assert [(d.kind, d.pencils) for d in f.feed(0.0)] == [("tare", -1)]
    f.feed(12.4)  # 2
    assert [(d.kind, d.pencils) for d in f.feed(6.2)] == [("removed", -1)]
    f.feed(12.4)  # put back: 1
    assert f.total == 3 + 1 + 2 + 1


def test_negative_weights_are_the_bin_off_the_pan_and_keep_the_baseline():
    f = Feeder()
    f.feed(0.0)
    f.feed(12.4)
    assert [d.kind for d in f.feed(-150.0)] == ["off_pan"]
    assert f.counter.baseline == pytest.approx(12.4)
    assert f.feed(12.4)[0].kind == "noise"  # put back unchanged: nothing
    f.feed(18.6)
    assert f.total == 3


def test_more_pencils_than_the_limit_at_once_is_not_an_exercise():
    f = Feeder(max_pencils_per_step=10)
    f.feed(0.0)
    assert [d.kind for d in f.feed(150.0)] == ["too_many"]
    f.feed(156.2)
    assert f.total == 1


def test_other_units_convert_to_grams_and_parts_counting_is_ignored():
    f = Feeder()
    f.feed(0.0)
    f.feed(6.2 / 28.349523125, unit="oz")  # 0.22 oz: one pencil
    assert f.total == 1
    ignored = f.feed(5, unit="PCS")
    assert [d.kind for d in ignored] == ["unit_ignored"]  # said once, not per reading
    assert "grams" in ignored[0].describe(6.2)
    f.feed(12.4)
    assert f.total == 2


def test_calibration_sets_the_pencil_weight_from_n_pencils():
    counter = ExerciseCounter(CounterSettings(pencil_grams=6.2))
    assert counter.calibrate(45.0, 5) == pytest.approx(9.0)
    assert counter.baseline == 45.0
    with pytest.raises(ValueError):
        counter.calibrate(0.0, 5)
    with pytest.raises(ValueError):
        counter.calibrate(10.0, 0)


def test_every_decision_describes_itself():
    f = Feeder()
    for grams in (0.0, 6.2, 7.0, 0.0, 12.4, 6.2, -40.0, 300.0):
        f.feed(grams)
    kinds = {d.kind for d in f.decisions}
    assert kinds == {"baseline", "counted", "noise", "tare", "removed", "off_pan", "too_many"}
    assert all(d.describe(6.2) for d in f.decisions)


@pytest.mark.parametrize(
    "bad",
    [
        {"pencil_grams": 0},
        {"stable_readings": 0},
        {"hold_seconds": -1},
        {"max_pencils_per_step": 51},
    ],
)
def test_settings_that_cannot_count_are_refused(bad):
    with pytest.raises(ValueError):
        CounterSettings(**bad)

"""Counting exercises from the balance's readings: pencils dropped into the bin (Tapus 2008 IV).

Pure: it is given readings and the time they were read, and says what happened.

The rule
--------
1. Only **stable** readings (no ``?``) count, converted to grams (oz, ozt, dwt and lb exactly;
   parts counting ``PCS`` has no mass and is ignored, with a warning when it starts).
2. **Debounce.** A new weight is *settled* once ``stable_readings`` consecutive stable
   readings lie within ``same_grams`` of their running mean and ``hold_seconds`` have passed
   since the first of them; the settled weight is that mean. A reading outside the band, or
   an unstable one, starts the wait again. Each run of readings settles once.
3. Each settled weight is compared with the **baseline** (the last settled weight):
   Δ = settled - baseline, n = round(Δ / pencil weight).

   - |Δ| < half a pencil: **noise** (drift, a touch). Nothing counted; the baseline follows.
   - n ≥ 1: **n exercises** counted; the baseline becomes the settled weight. More than
     ``max_pencils_per_step`` at once is not a patient's exercise (a hand, a second bin, the
     bin put back after being lifted off an un-tared pan): nothing counted, re-baselined.
   - n ≤ -1: pencils **taken out**, or a **tare** / emptied bin when it reads ~0. Nothing
     counted; the baseline drops to the settled weight, so pencils put back afterwards count
     again as exercises (moving them is what the patient does; counts are relative to the
     last stable baseline, not to a high-water mark).
   - settled below minus half a pencil: the bin is **off the pan** (after a tare with it on),
     or something was taken from a tared pan. Nothing counted and the baseline is **kept**, so
     putting the bin back unchanged counts nothing.
4. The first settled weight only sets the baseline (pencils already in the bin are not
   exercises), unless a baseline is given (a restarted bridge takes the one it wrote down).

Calibration: the pencil weight is the settled weight of ``n`` pencils in a tared bin over n.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from app.devices.scale.scout_pro import Reading

MAX_PENCILS_PER_EVENT = 50
"""The most exercises the server takes in one event: no more may count in one step."""

Kind = Literal[
    "baseline", "counted", "noise", "removed", "tare", "off_pan", "too_many", "unit_ignored"
]


@dataclass(frozen=True)
class CounterSettings:
    """How readings become exercises; see the module docstring for the rule."""

    pencil_grams: float = 6.2
    stable_readings: int = 3
    hold_seconds: float = 0.5
    same_grams: float | None = None  # default: a tenth of a pencil
    max_pencils_per_step: int = 10

    def __post_init__(self) -> None:
        if not self.pencil_grams > 0:
            raise ValueError("a pencil must weigh more than 0 g")
        if self.stable_readings < 1:
            raise ValueError("at least one stable reading is needed")
        if self.hold_seconds < 0:
            raise ValueError("the hold time cannot be negative")
        if not 1 <= self.max_pencils_per_step <= MAX_PENCILS_PER_EVENT:
            raise ValueError(
                f"at most 1-{MAX_PENCILS_PER_EVENT} pencils can count in one step "
                "(the server's limit)"
            )


@dataclass(frozen=True)
class Decision:
    """What a settled weight (or an unusable reading) meant for the count."""

    kind: Kind
    grams: float | None
    baseline_before: float | None
    baseline_after: float | None
    pencils: int = 0

    @property
    def counted(self) -> int:
        """Exercises this decision counts."""
        return self.pencils if self.kind == "counted" else 0

    def describe(self, pencil_grams: float) -> str:
        """The decision in words, for the bridge's log."""
        w = f"{self.grams:.2f} g" if self.grams is not None else "?"
        b = f"{self.baseline_before:.2f} g" if self.baseline_before is not None else "none"
        if self.kind == "baseline":
            return f"baseline set at {w}"
        if self.kind == "counted":
            return f"{self.pencils} exercise(s): {b} -> {w}"
        if self.kind == "noise":
            return f"change under half a pencil ({b} -> {w}): not counted"
        if self.kind == "removed":
            return f"{-self.pencils} pencil(s) taken out ({b} -> {w}): not counted, re-baselined"
        if self.kind == "tare":
            return f"tare or bin emptied ({b} -> {w}): not counted, re-baselined"
        if self.kind == "off_pan":
            return f"negative weight {w}: bin off the pan? not counted, baseline kept at {b}"
        if self.kind == "too_many":
            return (
                f"{self.pencils} pencils' worth at once ({b} -> {w}, {pencil_grams:.2f} g each) "
                "is not an exercise: not counted, re-baselined"
            )
        return "readings in parts counting (PCS) have no weight: set the balance to grams (0M)"


@dataclass
class _Run:
    """Consecutive stable readings within the band: a weight waiting to settle."""

    mean: float
    first_at: float
    readings: int = 1
    settled: bool = False


@dataclass
class ExerciseCounter:
    """Turns readings into Decisions by the rule above; holds the baseline and the pencil weight."""

    settings: CounterSettings = field(default_factory=CounterSettings)
    baseline: float | None = None
    pencil_grams: float = 0.0
    _run: _Run | None = None
    _ignoring_unit: str | None = None

    def __post_init__(self) -> None:
        self.pencil_grams = self.pencil_grams or self.settings.pencil_grams

    def settle(self, reading: Reading, now: float) -> float | None:
        """The settled weight in grams, if this reading completes a run (debounce, rule 2)."""
        grams = reading.grams
        if not reading.stable or grams is None:
            self._run = None
            return None
        run = self._run
        band = self.settings.same_grams
        if band is None:
            band = 0.1 * self.pencil_grams
        if run is None or abs(grams - run.mean) > band:
            self._run = run = _Run(mean=grams, first_at=now)
        else:
            run.readings += 1
            run.mean += (grams - run.mean) / run.readings
        ready = (
            run.readings >= self.settings.stable_readings
            and now - run.first_at >= self.settings.hold_seconds
        )
        if run.settled or not ready:
            return None
        run.settled = True
        return run.mean

    def feed(self, reading: Reading, now: float) -> Decision | None:
        """What this reading means for the count, or None while nothing has settled."""
        if reading.grams is None:
            self._run = None
            if self._ignoring_unit != reading.unit:
                self._ignoring_unit = reading.unit
                return Decision("unit_ignored", None, self.baseline, self.baseline)
            return None
        self._ignoring_unit = None
        settled = self.settle(reading, now)
        return None if settled is None else self.judge(settled)

    def judge(self, grams: float) -> Decision:
        """Rule 3: a settled weight against the baseline."""
        before = self.baseline
        half = self.pencil_grams / 2
        if grams < -half:
            return Decision("off_pan", grams, before, before)
        self.baseline = grams
        if before is None:
            return Decision("baseline", grams, None, grams)
        delta = grams - before
        pencils = round(delta / self.pencil_grams)
        if abs(delta) < half or pencils == 0:
            return Decision("noise", grams, before, grams)
        if pencils < 0:
            kind: Kind = "tare" if abs(grams) < half else "removed"
            return Decision(kind, grams, before, grams, pencils)
        if pencils > self.settings.max_pencils_per_step:
            return Decision("too_many", grams, before, grams, pencils)
        return Decision("counted", grams, before, grams, pencils)

    def calibrate(self, grams: float, pencils: int) -> float:
        """Set the pencil weight from the settled weight of ``pencils`` in a tared bin."""
        if pencils < 1:
            raise ValueError("calibrate with at least one pencil")
        if not grams > 0:
            raise ValueError(f"cannot calibrate on {grams:.2f} g: put the pencils in the bin")
        self.pencil_grams = grams / pencils
        self.baseline = grams
        return self.pencil_grams

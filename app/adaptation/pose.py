"""From motion-capture samples to Mitsunaga 2008's reward, pure (no clock, no database).

Fig. 1(a): the foreheads' positions and headings, projected on the horizontal plane and
captured at 60 Hz, are downsampled to 5 Hz; the human's movement is the sum of the distances
moved in the 200 ms steps of a behaviour, and the gaze is the share of the behaviour during
which the human's face points at the robot within +/-10 degrees (Fig. 1(b)).

    R = -0.2 x movement (mm) + 500 x gaze fraction        (Sec. II-B, the journal's equation)

The conference version (Mitsunaga 2005, Eq. 1) prints R = 0.2 x movement + 500 x gaze and
calls it a value "to be minimized", which would reward stepping back and punish gazing: the
journal corrected the sign of the movement term and maximises R, as here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

SAMPLE_HZ = 60.0  # the capture rate the device sends (Sec. III-A)
STEP_SECONDS = 0.2  # 5 Hz after downsampling (Fig. 1(a))
GAZE_CONE_DEGREES = 10.0  # Fig. 1(b)
MOVEMENT_WEIGHT = -0.2  # per millimetre (Sec. II-B)
GAZE_WEIGHT = 500.0
# A person walks at about 1.4 m/s and a capture glitch teleports a marker: a forehead moving
# faster than this between two samples is a glitch, not a movement.
MAX_SPEED_MM_PER_S = 4000.0
# Positions farther than this from the capture origin are not in any capture room.
MAX_COORDINATE_MM = 50_000.0
# A silence longer than this between samples is a gap: flagged; the step across it counts
# only its straight-line displacement.
GAP_SECONDS = 0.5
# Frames reach the server a little after their capture (a bridge posts a batch every half
# second, a network hiccups): a behaviour stays open this long after its end for them. The
# server's clock closes it then; a frame at or after its end closes it at once. A constant,
# so a session's log replays alike (docs/mitsunaga.md, "Timing").
LATE_SECONDS = 2.0
# A behaviour with fewer 5 Hz points than this share of its length is not scored: the
# learner would judge it on too little.
MIN_COVERAGE = 0.5


@dataclass(frozen=True)
class Pose:
    """A forehead on the horizontal plane: millimetres, heading in radians CCW from x."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Sample:
    """One motion-capture frame: its time (epoch seconds), the human's and the robot's pose."""

    t: float
    human: Pose
    robot: Pose

    def to_point(self) -> list[float]:
        """The compact form kept in the session's log: [t, hx, hy, hh, rx, ry, rh]."""
        h, r = self.human, self.robot
        return [self.t, h.x, h.y, h.heading, r.x, r.y, r.heading]

    @classmethod
    def from_point(cls, point: list[float]) -> Sample:
        t, hx, hy, hh, rx, ry, rh = (float(v) for v in point)
        return cls(t, Pose(hx, hy, hh), Pose(rx, ry, rh))


@dataclass(frozen=True)
class Checked:
    """A batch sorted into samples to use and samples refused or flagged, with reasons."""

    accepted: list[Sample]
    rejected: list[dict[str, Any]]  # {"index", "reason"}
    flagged: list[dict[str, Any]]  # accepted, with a warning: {"index", "reason"}


def _problem(s: Sample) -> str | None:
    for who, pose in (("human", s.human), ("robot", s.robot)):
        if not math.isfinite(pose.x + pose.y + pose.heading):  # rare: find which one
            for name in ("x", "y", "heading"):
                if not math.isfinite(getattr(pose, name)):
                    return f"{who}.{name} is not a finite number"
        if max(abs(pose.x), abs(pose.y)) > MAX_COORDINATE_MM:
            return f"{who} is more than {MAX_COORDINATE_MM / 1000:.0f} m from the capture origin"
    return None


def _distance(a: Pose, b: Pose) -> float:
    return math.hypot(a.x - b.x, a.y - b.y)


def check(samples: list[Sample], previous: Sample | None) -> Checked:
    """Refuse the samples nobody can use, keep the others in time order.

    Refused: non-finite or far-off values, a time not after the last sample kept (out of
    order or duplicated), and a forehead faster than MAX_SPEED_MM_PER_S since the last
    sample kept (a capture glitch). Flagged: a gap of more than GAP_SECONDS.
    """
    accepted: list[Sample] = []
    rejected: list[dict[str, Any]] = []
    flagged: list[dict[str, Any]] = []
    last = previous
    for index, s in enumerate(samples):
        reason = _problem(s)
        if reason is None and last is not None:
            dt = s.t - last.t
            if dt == 0:
                reason = "duplicated time: a sample at this time was already received"
            elif dt < 0:
                reason = f"out of order: {-dt:.3f} s before the sample received before it"
            else:
                for who in ("human", "robot"):
                    moved = _distance(getattr(s, who), getattr(last, who))
                    if moved / dt > MAX_SPEED_MM_PER_S:
                        reason = (
                            f"impossible jump: the {who} moved {moved:.0f} mm in {dt:.3f} s "
                            f"(more than {MAX_SPEED_MM_PER_S / 1000:g} m/s)"
                        )
                        break
        if reason is not None:
            rejected.append({"index": index, "reason": reason})
            continue
        if last is not None and s.t - last.t > GAP_SECONDS:
            flagged.append(
                {"index": index, "reason": f"gap: no sample for {s.t - last.t:.2f} s before it"}
            )
        accepted.append(s)
        last = s
    return Checked(accepted, rejected, flagged)


def step_of(t: float) -> int:
    """The 200 ms step a time falls in (steps counted from the epoch)."""
    # Whole seconds apart from the fraction: epoch seconds carry only ~0.2 us of precision,
    # and a frame on a step's edge must not fall into the step before.
    whole = math.floor(t)
    per_second = round(1 / STEP_SECONDS)
    return whole * per_second + math.floor((t - whole) / STEP_SECONDS + 1e-4)


def downsample(samples: list[Sample], previous: Sample | None) -> list[Sample]:
    """5 Hz from 60 Hz: the first sample of each 200 ms step (Fig. 1(a)).

    ``previous`` is the last 5 Hz point kept before this batch: a batch that starts inside
    its step adds nothing to that step.
    """
    kept: list[Sample] = []
    last_step = None if previous is None else step_of(previous.t)
    for s in samples:
        step = step_of(s.t)
        if last_step is None or step > last_step:
            kept.append(s)
            last_step = step
    return kept


def gazing(s: Sample) -> bool:
    """Whether the human's face points at the robot within +/-10 degrees (Fig. 1(b))."""
    toward = math.atan2(s.robot.y - s.human.y, s.robot.x - s.human.x)
    off = (s.human.heading - toward + math.pi) % (2 * math.pi) - math.pi
    return abs(math.degrees(off)) <= GAZE_CONE_DEGREES + 1e-9


def reward(movement_mm: float, gaze_fraction: float) -> float:
    """Mitsunaga 2008, Sec. II-B (journal version): comfort gazes, discomfort moves away."""
    return MOVEMENT_WEIGHT * movement_mm + GAZE_WEIGHT * gaze_fraction


@dataclass
class BehaviourScore:
    """The body signals of one behaviour so far, point by point at 5 Hz."""

    points: int = 0
    gazing: int = 0
    movement_mm: float = 0.0

    def add(self, point: Sample, before: Sample | None) -> None:
        """Count a 5 Hz point; the step from ``before`` to it is movement of this behaviour."""
        self.points += 1
        self.gazing += gazing(point)
        if before is not None:
            self.movement_mm += _distance(point.human, before.human)

    @property
    def gaze_fraction(self) -> float | None:
        return None if self.points == 0 else self.gazing / self.points

    def covers(self, seconds: float) -> bool:
        """Enough points to score a behaviour of ``seconds``."""
        return self.points >= MIN_COVERAGE * seconds / STEP_SECONDS

    def reward(self) -> float | None:
        fraction = self.gaze_fraction
        return None if fraction is None else reward(self.movement_mm, fraction)

    def to_json(self) -> dict[str, Any]:
        return {"points": self.points, "gazing": self.gazing, "movement_mm": self.movement_mm}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> BehaviourScore:
        return cls(int(data["points"]), int(data["gazing"]), float(data["movement_mm"]))

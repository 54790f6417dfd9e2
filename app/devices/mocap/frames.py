"""A motion-capture frame, its form on the wire, and recorded frames read from a file.

A frame is the person's and the robot's forehead on the horizontal plane (Mitsunaga 2008,
Fig. 1(a)): x and y in mm, heading in radians counter-clockwise from the x axis. A replay
file holds one frame a line, in time order, ``t`` in seconds from any origin:

- JSON lines: ``{"t": 0.0167, "human": {"x": 0, "y": 0, "heading": 0},
  "robot": {"x": 1000, "y": 0, "heading": 3.1416}}`` (blank lines and ``#`` lines skipped);
- CSV with the header ``t,human_x,human_y,human_heading,robot_x,robot_y,robot_heading``
  (columns in any order).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

POSE_FIELDS = ("x", "y", "heading")
CSV_COLUMNS = ("t", *(f"{who}_{f}" for who in ("human", "robot") for f in POSE_FIELDS))


class FrameError(Exception):
    """Recorded frames that cannot be replayed; the message names the line and the fault."""


@dataclass(frozen=True)
class Frame:
    """One capture: its time on the source's clock (seconds) and the two foreheads."""

    t: float
    human: tuple[float, float, float]
    robot: tuple[float, float, float]

    def sample(self, at: datetime) -> dict[str, Any]:
        """The frame as POST /pose-samples takes it, captured at server time ``at``."""
        return {
            "t": at.isoformat(),
            "human": dict(zip(POSE_FIELDS, self.human, strict=True)),
            "robot": dict(zip(POSE_FIELDS, self.robot, strict=True)),
        }


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise FrameError(f"{where} is not a number: {value!r}")
    try:
        return float(value)
    except ValueError:
        raise FrameError(f"{where} is not a number: {value!r}") from None


def _pose(value: Any, where: str) -> tuple[float, float, float]:
    if not isinstance(value, dict) or set(value) != set(POSE_FIELDS):
        raise FrameError(f"{where} needs exactly x, y and heading, not {value!r}")
    return tuple(_number(value[f], f"{where}.{f}") for f in POSE_FIELDS)  # type: ignore[return-value]


def _json_frames(lines: list[str], path: Path) -> list[Frame]:
    frames = []
    for number, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"{path}:{number}"
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            raise FrameError(f"{where}: not JSON ({exc.msg})") from None
        if not isinstance(record, dict) or set(record) != {"t", "human", "robot"}:
            raise FrameError(f"{where}: a frame is {{t, human, robot}}")
        frames.append(
            Frame(
                _number(record["t"], f"{where}: t"),
                _pose(record["human"], f"{where}: human"),
                _pose(record["robot"], f"{where}: robot"),
            )
        )
    return frames


def _csv_frames(lines: list[str], path: Path) -> list[Frame]:
    reader = csv.DictReader(lines)
    missing = set(CSV_COLUMNS) - set(reader.fieldnames or ())
    if missing:
        raise FrameError(
            f"{path}: the CSV header lacks {', '.join(sorted(missing))} "
            f"(it needs {','.join(CSV_COLUMNS)})"
        )
    frames = []
    for row in reader:
        where = f"{path}:{reader.line_num}"
        v = {c: _number(row[c], f"{where}: {c}") for c in CSV_COLUMNS}
        frames.append(
            Frame(
                v["t"],
                (v["human_x"], v["human_y"], v["human_heading"]),
                (v["robot_x"], v["robot_y"], v["robot_heading"]),
            )
        )
    return frames


def read_frames(path: str | Path) -> list[Frame]:
    """A replay file's frames, checked: in time order, finite times; FrameError if not."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise FrameError(f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise FrameError(f"{path} is not a text file") from None
    lines = text.splitlines()
    first = next((line for line in lines if line.strip() and not line.startswith("#")), None)
    if first is None:
        raise FrameError(f"{path} holds no frame")
    frames = (
        _json_frames(lines, path) if first.lstrip().startswith("{") else _csv_frames(lines, path)
    )
    if not frames:
        raise FrameError(f"{path} holds no frame")
    for before, frame in itertools.pairwise(frames):
        if not math.isfinite(frame.t):
            raise FrameError(f"{path}: a frame's time is {frame.t}")
        if frame.t <= before.t:
            raise FrameError(
                f"{path}: frames must be in time order; t {frame.t:g} follows t {before.t:g}"
            )
    if not math.isfinite(frames[0].t):
        raise FrameError(f"{path}: a frame's time is {frames[0].t}")
    return frames


def write_frames(path: str | Path, frames: list[Frame]) -> None:
    """Frames as a JSON-lines replay file (what ``read_frames`` reads)."""
    with Path(path).open("w", encoding="utf-8") as out:
        for f in frames:
            human, robot = (dict(zip(POSE_FIELDS, p, strict=True)) for p in (f.human, f.robot))
            out.write(json.dumps({"t": f.t, "human": human, "robot": robot}) + "\n")

"""Parameter spaces: the robot behaviours a learner may choose from."""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from typing import Any

from app.adaptation.errors import AdaptationError

# A behaviour is one value per parameter, in the space's order: a level Id (1, 2, ...)
# for an ordinal parameter, a physical value for a continuous one.
Behaviour = tuple[int | float, ...]

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def round_half_up(x: float) -> int:
    """Round to the nearest integer, halves upwards (numpy's round is half-to-even)."""
    return math.floor(x + 0.5)


def _check_name(name: str) -> None:
    if not isinstance(name, str) or not _NAME.match(name):
        raise AdaptationError(
            f"parameter name {name!r} must start with a lowercase letter and hold only "
            "lowercase letters, digits and underscores"
        )


# A histogram of time at each value has at most this many bars.
MAX_BINS = 24


def _decimals(x: float) -> int:
    for d in range(4):
        if abs(round(x, d) - x) < 1e-9:
            return d
    return 3


@dataclass(frozen=True)
class Bin:
    """One bar of a histogram of time per value: values from ``low`` up to ``high``."""

    key: str
    label: str
    low: float
    high: float

    def to_json(self) -> dict[str, Any]:
        return {"key": self.key, "label": self.label, "low": self.low, "high": self.high}


@dataclass(frozen=True)
class OrdinalParameter:
    """Levels with labels (and optional physical values); moves only between neighbours.

    ``ordered`` says whether the levels lie on a scale (distances, speeds, styles from
    coach-like to nurturing) or are merely categories numbered by Id (the voices of
    Tapus 2008, Table IV): a level two Ids away is then no further than one Id away.
    """

    name: str
    title: str
    labels: tuple[str, ...]
    values: tuple[float, ...] | None = None
    unit: str | None = None
    initial: int = 1
    step: int = 1
    ordered: bool = True
    kind: str = field(default="ordinal", init=False)

    def __post_init__(self) -> None:
        _check_name(self.name)
        object.__setattr__(self, "labels", tuple(self.labels))
        if self.values is not None:
            object.__setattr__(self, "values", tuple(float(v) for v in self.values))
        if len(self.labels) < 2:
            raise AdaptationError(f"parameter {self.name!r} needs at least 2 levels")
        if any(not isinstance(lab, str) or not lab.strip() for lab in self.labels):
            raise AdaptationError(f"parameter {self.name!r} has an empty level label")
        if len(set(self.labels)) != len(self.labels):
            raise AdaptationError(f"parameter {self.name!r} has repeated level labels")
        if self.values is not None and len(self.values) != len(self.labels):
            raise AdaptationError(
                f"parameter {self.name!r} has {len(self.labels)} labels "
                f"but {len(self.values)} values"
            )
        if isinstance(self.initial, bool) or not isinstance(self.initial, int):
            raise AdaptationError(f"parameter {self.name!r}: initial level must be an integer")
        if not 1 <= self.initial <= self.size:
            raise AdaptationError(
                f"parameter {self.name!r}: initial level {self.initial} is outside 1..{self.size}"
            )
        if isinstance(self.step, bool) or not isinstance(self.step, int) or self.step < 1:
            raise AdaptationError(f"parameter {self.name!r}: step must be a whole number of levels")
        if self.step >= self.size:
            raise AdaptationError(
                f"parameter {self.name!r}: step {self.step} is not smaller than its "
                f"{self.size} levels"
            )

    @property
    def size(self) -> int:
        return len(self.labels)

    @property
    def levels(self) -> range:
        """The level Ids, 1 to size."""
        return range(1, self.size + 1)

    @property
    def low(self) -> float:
        return 1.0

    @property
    def high(self) -> float:
        return float(self.size)

    def clip(self, x: float) -> float:
        return min(max(float(x), self.low), self.high)

    def realise(self, x: float) -> int:
        """The level a continuous policy coordinate stands for."""
        return round_half_up(self.clip(x))

    def check(self, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
            raise AdaptationError(f"{self.name}: level {value!r} is not a whole number")
        if not 1 <= value <= self.size:
            raise AdaptationError(f"{self.name}: level {value} is outside 1..{self.size}")
        return int(value)

    def steps_between(self, a: float, b: float) -> float:
        return abs(a - b) if self.ordered else float(a != b)

    def describe(self, level: int) -> dict[str, Any]:
        return {
            "name": self.name,
            "level": level,
            "label": self.format(level),
            "value": None if self.values is None else self.values[level - 1],
            "unit": self.unit,
        }

    # --- how the parameter shows itself (../shared/ARCHITECTURE.md, principle 9) ---------

    trace = "steps"  # the robot moves from level to level: a policy chart draws steps

    def format(self, level: float) -> str:
        """The level's label, e.g. 'Coach-like' or '0.7 m'."""
        return self.labels[round_half_up(self.clip(level)) - 1]

    def bins(self) -> list[Bin]:
        """One histogram bin per level, centred on its Id."""
        return [Bin(str(lv), self.format(lv), lv - 0.5, lv + 0.5) for lv in self.levels]

    def bin_key(self, level: float) -> str:
        return str(round_half_up(self.clip(level)))

    def axis(self) -> dict[str, Any]:
        """Where a chart puts the parameter: its levels as ticks, labelled."""
        return {
            "range": [0.5, self.size + 0.5],
            "ticks": [{"value": lv, "label": self.format(lv)} for lv in self.levels],
        }

    def recorded_as(self) -> tuple[str, str, str]:
        """How a table records a value: its data type, unit and what it is, in words."""
        return "integer", "level Id", "as the level Id of the paper's tables (1 = first level)"

    def entry(self) -> dict[str, Any]:
        """How a person enters a value by hand (override, survey): a choice of levels."""
        return {
            "input": "choice",
            "label": "Level",
            "choices": [{"value": lv, "label": self.format(lv)} for lv in self.levels],
            "hint": "one of the levels",
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "name": self.name,
            "title": self.title,
            "labels": list(self.labels),
            "values": None if self.values is None else list(self.values),
            "unit": self.unit,
            "initial": self.initial,
            "step": self.step,
            "ordered": self.ordered,
        }


@dataclass(frozen=True)
class ContinuousParameter:
    """A bounded real value searched with a fixed step epsilon."""

    name: str
    title: str
    low: float
    high: float
    step: float
    initial: float
    unit: str | None = None
    kind: str = field(default="continuous", init=False)

    def __post_init__(self) -> None:
        _check_name(self.name)
        for attr in ("low", "high", "step", "initial"):
            value = getattr(self, attr)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise AdaptationError(f"parameter {self.name!r}: {attr} must be a number")
            if not math.isfinite(value):
                raise AdaptationError(f"parameter {self.name!r}: {attr} must be finite")
            object.__setattr__(self, attr, float(value))
        if not self.low < self.high:
            raise AdaptationError(f"parameter {self.name!r}: low must be below high")
        if not 0 < self.step < self.high - self.low:
            raise AdaptationError(
                f"parameter {self.name!r}: step must be positive and smaller than the range"
            )
        if not self.low <= self.initial <= self.high:
            raise AdaptationError(
                f"parameter {self.name!r}: initial {self.initial} is outside "
                f"[{self.low}, {self.high}]"
            )

    def clip(self, x: float) -> float:
        return min(max(float(x), self.low), self.high)

    def realise(self, x: float) -> float:
        return self.clip(x)

    def check(self, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise AdaptationError(f"{self.name}: {value!r} is not a number")
        if not self.low <= value <= self.high:
            raise AdaptationError(f"{self.name}: {value} is outside [{self.low}, {self.high}]")
        return float(value)

    def steps_between(self, a: float, b: float) -> float:
        return abs(a - b) / self.step

    def describe(self, value: float) -> dict[str, Any]:
        return {
            "name": self.name,
            "level": None,
            "label": self.format(value),
            "value": value,
            "unit": self.unit,
        }

    # --- how the parameter shows itself (../shared/ARCHITECTURE.md, principle 9) ---------

    trace = "line"  # a value that moves by fractions of a step: a policy chart draws a trace

    @property
    def decimals(self) -> int:
        """Enough decimals to tell the bounds, the start and a step apart (at most 3)."""
        return max(_decimals(x) for x in (self.low, self.high, self.step, self.initial))

    def format(self, value: float) -> str:
        """The value with its unit, e.g. '0.65 m'."""
        unit = f" {self.unit}" if self.unit else ""
        return f"{float(value):.{self.decimals}f}{unit}"

    def bins(self) -> list[Bin]:
        """Histogram bins one step epsilon wide from the lower bound (wider if they would
        be more than MAX_BINS): the unit the learner moves in and deviations are told in
        (Mitsunaga 2008, Table II)."""
        count = math.ceil((self.high - self.low) / self.step - 1e-9)
        width = self.step * math.ceil(count / MAX_BINS)
        count = math.ceil((self.high - self.low) / width - 1e-9)
        edges = [round(min(self.low + k * width, self.high), 9) for k in range(count)]
        edges.append(self.high)
        number = f"{{:.{self.decimals}f}}"
        unit = f" {self.unit}" if self.unit else ""
        return [
            Bin(number.format(lo), f"{number.format(lo)}\u2013{number.format(hi)}{unit}", lo, hi)
            for lo, hi in itertools.pairwise(edges)
        ]

    def bin_key(self, value: float) -> str:
        bins = self.bins()
        for b in bins:
            if float(value) < b.high:
                return b.key
        return bins[-1].key

    def axis(self) -> dict[str, Any]:
        """Where a chart puts the parameter: its bounds, with a few round ticks."""
        margin = 0.04 * (self.high - self.low)
        bins = self.bins()
        every = max(1, math.ceil(len(bins) / 6))
        ticks = [b.low for b in bins[::every]]
        # The upper bound is a tick unless it would crowd the last one.
        if self.high - ticks[-1] > 0.5 * every * (bins[0].high - bins[0].low):
            ticks.append(self.high)
        return {
            "range": [self.low - margin, self.high + margin],
            "ticks": [{"value": t, "label": self.format(t)} for t in ticks],
        }

    def recorded_as(self) -> tuple[str, str, str]:
        """How a table records a value: its data type, unit and what it is, in words."""
        words = f"as a value in {self.unit}" if self.unit else "as a value"
        return "number", self.unit or "", words

    def entry(self) -> dict[str, Any]:
        """How a person enters a value by hand (override, survey): a number within bounds."""
        return {
            "input": "number",
            "label": f"Value ({self.unit})" if self.unit else "Value",
            "min": self.low,
            "max": self.high,
            "step": 10.0**-self.decimals,
            "unit": self.unit,
            "hint": f"{self.format(self.low)} to {self.format(self.high)}",
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "name": self.name,
            "title": self.title,
            "low": self.low,
            "high": self.high,
            "step": self.step,
            "initial": self.initial,
            "unit": self.unit,
        }


Parameter = OrdinalParameter | ContinuousParameter


def display(parameter: Parameter) -> dict[str, Any]:
    """What a client needs to show, chart and enter a parameter, served by the API."""
    return {
        **parameter.to_json(),
        "trace": parameter.trace,
        "axis": parameter.axis(),
        "bins": [b.to_json() for b in parameter.bins()],
        "entry": parameter.entry(),
    }


def parameter_from_json(data: dict[str, Any]) -> Parameter:
    """Rebuild a parameter from its ``to_json`` form."""
    fields = dict(data)
    kind = fields.pop("kind", None)
    try:
        if kind == "ordinal":
            return OrdinalParameter(**fields)
        if kind == "continuous":
            return ContinuousParameter(**fields)
    except TypeError as exc:
        raise AdaptationError(f"parameter {data.get('name')!r}: {exc}") from None
    raise AdaptationError(f"parameter kind must be 'ordinal' or 'continuous', not {kind!r}")


@dataclass(frozen=True)
class Space:
    """An ordered set of parameters; behaviours are tuples in this order."""

    parameters: tuple[Parameter, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", tuple(self.parameters))
        if not self.parameters:
            raise AdaptationError("a parameter space needs at least one parameter")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise AdaptationError(f"repeated parameter names in {names}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def ordinal(self) -> bool:
        return all(isinstance(p, OrdinalParameter) for p in self.parameters)

    def __len__(self) -> int:
        return len(self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise AdaptationError(f"no parameter {name!r}; this space has {', '.join(self.names)}")

    def index(self, name: str) -> int:
        return self.names.index(self[name].name)

    def initial(self) -> Behaviour:
        return tuple(p.initial for p in self.parameters)

    def realise(self, policy: list[float] | tuple[float, ...]) -> Behaviour:
        """The behaviour a continuous policy vector stands for."""
        return tuple(p.realise(x) for p, x in zip(self.parameters, policy, strict=True))

    def check(self, behaviour: Any) -> Behaviour:
        """Validate a behaviour given as a sequence or as a {name: value} mapping."""
        if isinstance(behaviour, dict):
            unknown = set(behaviour) - set(self.names)
            if unknown:
                raise AdaptationError(f"unknown parameters {sorted(unknown)}")
            missing = [n for n in self.names if n not in behaviour]
            if missing:
                raise AdaptationError(f"missing parameters {missing}")
            behaviour = [behaviour[n] for n in self.names]
        if len(behaviour) != len(self.parameters):
            raise AdaptationError(
                f"a behaviour needs {len(self.parameters)} values ({', '.join(self.names)})"
            )
        return tuple(p.check(v) for p, v in zip(self.parameters, behaviour, strict=True))

    def as_dict(self, behaviour: Behaviour) -> dict[str, int | float]:
        return dict(zip(self.names, behaviour, strict=True))

    def describe(self, behaviour: Behaviour) -> list[dict[str, Any]]:
        return [p.describe(v) for p, v in zip(self.parameters, behaviour, strict=True)]

    def to_json(self) -> list[dict[str, Any]]:
        return [p.to_json() for p in self.parameters]

    def display(self) -> list[dict[str, Any]]:
        return [display(p) for p in self.parameters]

    def labels(self, behaviour: dict[str, int | float]) -> dict[str, str]:
        """Each parameter of a {name: value} behaviour in words."""
        return {p.name: p.format(behaviour[p.name]) for p in self.parameters if p.name in behaviour}

    @classmethod
    def from_json(cls, data: list[dict[str, Any]]) -> Space:
        return cls(tuple(parameter_from_json(d) for d in data))

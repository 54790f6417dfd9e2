"""The OHAUS Scout Pro balance's RS232 protocol as data: readings and commands.

Tapus 2008 Sec. IV-A: the bin the patient fills with pencils stands on a Scout Pro on RS232.
Pure: nothing here reads a port or a clock (app/devices/common/serial_port.py opens ports;
the balance's line settings, 2400 7N1, are SerialSettings' defaults in
app/devices/common/serial_settings.py).

Output line (ASCII, CRLF): a right-justified 12-character weight field, a space, the unit, a
space, ``?`` when unstable (blank when stable), optionally a legend (``TOTAL`` in accumulate
mode, the elapsed ``hh:mm:ss`` in interval printing), e.g. ``"       12.72 g    ?"``.
Lines are split on whitespace rather than trusting the columns.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from typing import Literal

UNITS = ("g", "oz", "ozt", "dwt", "PCS", "lb")
"""The units in the order of the ``xM`` command: ``0M`` is grams ... ``5M`` pounds."""

GRAMS_PER_UNIT = {
    "g": 1.0,
    "oz": 28.349523125,
    "ozt": 31.1034768,
    "dwt": 1.55517384,
    "lb": 453.59237,
}
"""Exact conversion factors to grams; parts counting (PCS) has none."""

WEIGHT_WIDTH = 12
UNIT_WIDTH = 4
OVERLOAD_MARKERS = ("OL", "-OL", "+OL", "Err", "ERR")
MAX_LINE = 80
_NUMBER = re.compile(r"^-?\d+(\.\d+)?$|^-?\.\d+$")


class ScaleProtocolError(ValueError):
    """A line or command that is not valid Scout Pro protocol; the message says why."""


@dataclass(frozen=True)
class Reading:
    """One weight the balance printed, exactly as printed (``weight`` keeps its decimals)."""

    weight: Decimal
    unit: str
    stable: bool
    legend: str = ""

    @property
    def grams(self) -> float | None:
        """The weight in grams, or None in parts counting (PCS) where there is no mass."""
        factor = GRAMS_PER_UNIT.get(self.unit)
        return None if factor is None else float(self.weight) * factor


def parse_reading(line: str | bytes) -> Reading:
    """A reading from one output line (with or without its CRLF); ScaleProtocolError if not."""
    if isinstance(line, bytes):
        try:
            line = line.decode("ascii")
        except UnicodeDecodeError:
            raise ScaleProtocolError(f"not ASCII (garbage bytes?): {line[:40]!r}") from None
    text = line.removesuffix("\n").removesuffix("\r")
    if len(text) > MAX_LINE:
        raise ScaleProtocolError(f"line too long ({len(text)} characters): {text[:40]!r}...")
    if not text.isascii() or any(not c.isprintable() for c in text):
        raise ScaleProtocolError(f"control characters in line (garbage bytes?): {text!r}")
    tokens = text.split()
    if not tokens:
        raise ScaleProtocolError("empty line")
    if tokens[0] in ("-", "+") and len(tokens) > 1:
        # A sign printed apart from the digits: "-   12.72 g".
        tokens = [tokens[0].replace("+", "") + tokens[1], *tokens[2:]]
    head = tokens[0]
    if head in OVERLOAD_MARKERS or head.lstrip("-+").upper() in ("OL", "ERR"):
        raise ScaleProtocolError(f"overload or error marker, no weight: {text.strip()!r}")
    if not _NUMBER.match(head):
        raise ScaleProtocolError(f"weight {head!r} is not a number: {text.strip()!r}")
    if len(tokens) < 2:
        raise ScaleProtocolError(f"no unit after the weight (partial line?): {text.strip()!r}")
    unit = tokens[1]
    if unit not in UNITS:
        raise ScaleProtocolError(
            f"unknown unit {unit!r} (known: {', '.join(UNITS)}): {text.strip()!r}"
        )
    rest = tokens[2:]
    stable = not (rest and rest[0] == "?")
    if not stable:
        rest = rest[1:]
    try:
        weight = Decimal(head)
    except InvalidOperation:  # pragma: no cover - the pattern above admits only numbers
        raise ScaleProtocolError(f"weight {head!r} is not a number") from None
    return Reading(weight=weight, unit=unit, stable=stable, legend=" ".join(rest))


def format_reading(reading: Reading) -> str:
    """The output line the balance prints for a reading, without its CRLF."""
    weight = str(reading.weight)
    if reading.legend.split()[:1] == ["?"]:
        raise ScaleProtocolError("a legend cannot start with '?': it would read as unstable")
    if len(weight) > WEIGHT_WIDTH:
        raise ScaleProtocolError(f"weight {weight} does not fit {WEIGHT_WIDTH} characters")
    line = f"{weight:>{WEIGHT_WIDTH}} {reading.unit:<{UNIT_WIDTH}} {' ' if reading.stable else '?'}"
    return f"{line} {reading.legend}" if reading.legend else line


def weight_text(value: float, decimals: int) -> Decimal:
    """A float rounded to the balance's resolution, as the Decimal it would print."""
    text = f"{value:.{decimals}f}"
    if text.lstrip("-").strip("0.") == "":
        text = text.lstrip("-")  # the balance never prints "-0.00"
    return Decimal(text)


# Commands -------------------------------------------------------------------------------

AutoPrintMode = Literal["off", "stable", "continuous"] | int


@dataclass(frozen=True)
class Print:
    """``P``: print the displayed weight now."""


@dataclass(frozen=True)
class Tare:
    """``T``: tare, as pressing ON-ZERO."""


@dataclass(frozen=True)
class AutoPrint:
    """``0A`` off, ``SA`` on stability, ``CA`` continuous, ``nA`` every n seconds (1-3600)."""

    mode: AutoPrintMode


@dataclass(frozen=True)
class StableOnly:
    """``0S`` prints unstable data too, ``1S`` prints stable data only."""

    on: bool


@dataclass(frozen=True)
class ModeQuery:
    """``?``: print the current mode."""


@dataclass(frozen=True)
class Version:
    """``V``: print the software version."""


@dataclass(frozen=True)
class SetUnit:
    """``0M``-``5M``: weigh in g, oz, ozt, dwt, PCS (parts counting) or lb."""

    unit: str


Command = Print | Tare | AutoPrint | StableOnly | ModeQuery | Version | SetUnit
MAX_INTERVAL = 3600


def parse_command(text: str | bytes) -> Command:
    """A command from its text (a trailing CR or CRLF allowed); ScaleProtocolError if unknown."""
    if isinstance(text, bytes):
        try:
            text = text.decode("ascii")
        except UnicodeDecodeError:
            raise ScaleProtocolError(f"command is not ASCII: {text[:20]!r}") from None
    body = text.removesuffix("\n").removesuffix("\r").strip()
    simple = {"P": Print(), "T": Tare(), "?": ModeQuery(), "V": Version()}
    if body.upper() in simple:
        return simple[body.upper()]
    upper = body.upper()
    if upper == "SA":
        return AutoPrint("stable")
    if upper == "CA":
        return AutoPrint("continuous")
    if upper.endswith("A") and upper[:-1].isdigit():
        seconds = int(upper[:-1])
        if seconds == 0:
            return AutoPrint("off")
        if seconds > MAX_INTERVAL:
            raise ScaleProtocolError(f"auto-print interval {seconds} s is not 1-{MAX_INTERVAL}")
        return AutoPrint(seconds)
    if upper in ("0S", "1S"):
        return StableOnly(upper == "1S")
    if upper.endswith("M") and upper[:-1].isdigit():
        index = int(upper[:-1])
        if index >= len(UNITS):
            raise ScaleProtocolError(f"unit {body!r} is not 0M-{len(UNITS) - 1}M")
        return SetUnit(UNITS[index])
    raise ScaleProtocolError(f"not a Scout Pro command: {body!r}")


def format_command(command: Command) -> str:
    """A command's text, without its terminator."""
    match command:
        case Print():
            return "P"
        case Tare():
            return "T"
        case ModeQuery():
            return "?"
        case Version():
            return "V"
        case StableOnly(on=on):
            return "1S" if on else "0S"
        case SetUnit(unit=unit):
            if unit not in UNITS:
                raise ScaleProtocolError(f"unknown unit {unit!r} (known: {', '.join(UNITS)})")
            return f"{UNITS.index(unit)}M"
        case AutoPrint(mode=mode):
            names = {"off": "0A", "stable": "SA", "continuous": "CA"}
            if isinstance(mode, str) and mode in names:
                return names[mode]
            if isinstance(mode, int) and not isinstance(mode, bool) and 1 <= mode <= MAX_INTERVAL:
                return f"{mode}A"
            raise ScaleProtocolError(
                f"auto-print mode {mode!r} is not off, stable, continuous or 1-{MAX_INTERVAL} s"
            )
    raise ScaleProtocolError(f"not a command: {command!r}")


def encode_command(command: Command, terminator: str = "\r\n") -> bytes:
    """The bytes to send for a command, ending in CR or CRLF."""
    if terminator not in ("\r", "\r\n"):
        raise ScaleProtocolError("a command ends in CR or CRLF")
    return (format_command(command) + terminator).encode("ascii")

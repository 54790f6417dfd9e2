"""A simulated OHAUS Scout Pro on a serial line, to run the bridge without the balance.

It answers the Scout Pro commands (app/devices/scale/scout_pro.py), prints on demand, on
stability, continuously or every n seconds, adds weight noise, and marks readings unstable while
the pan settles after a change. Pencils are dropped into or taken out of the bin with ``drop``
and ``remove`` from any thread. Time comes from ``clock`` so tests need not wait for it. It
talks on a Link (app/devices/scale/links.py); ``attune scale simulate`` is in
app/devices/scale/cli.py.
"""

from __future__ import annotations

import logging
import random
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from app.devices.common.serial_port import open_pty_pair
from app.devices.scale.links import Link, PtyLink
from app.devices.scale.scout_pro import (
    GRAMS_PER_UNIT,
    UNITS,
    AutoPrint,
    AutoPrintMode,
    ModeQuery,
    Print,
    Reading,
    ScaleProtocolError,
    SetUnit,
    StableOnly,
    Tare,
    Version,
    format_command,
    format_reading,
    parse_command,
    weight_text,
)

log = logging.getLogger("attune.scale.simulator")

VERSION_LINE = "SCOUT PRO SIMULATOR 1.00"
DECIMALS = {"g": 2, "oz": 3, "ozt": 3, "dwt": 2, "lb": 4, "PCS": 0}


@dataclass(frozen=True)
class SimulatorSettings:
    """The simulated balance and bin; defaults as in a Scout Pro fresh from the factory."""

    pencil_grams: float = 6.2
    noise_sd: float = 0.02
    settle_seconds: float = 1.5
    continuous_seconds: float = 0.1
    capacity_grams: float = 2000.0
    load_grams: float = 0.0
    auto_print: AutoPrintMode = "off"
    stable_only: bool = False
    unit: str = "g"
    seed: int | None = None

    def __post_init__(self) -> None:
        if not self.pencil_grams > 0:
            raise ValueError("a pencil must weigh more than 0 g")
        if self.noise_sd < 0 or self.settle_seconds < 0:
            raise ValueError("noise and settling time cannot be negative")
        if not self.continuous_seconds > 0:
            raise ValueError("the continuous print period must be positive")
        if self.unit not in UNITS:
            raise ValueError(f"unknown unit {self.unit!r}; known: {', '.join(UNITS)}")
        format_command(AutoPrint(self.auto_print))  # raises for a mode that does not exist


class ScaleSimulator:
    """A Scout Pro with a bin on its pan, talking on a Link; ``start()`` serves it in a thread."""

    def __init__(
        self,
        link: Link | None = None,
        settings: SimulatorSettings | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.link = link
        self.settings = settings = settings or SimulatorSettings()
        self.clock = clock
        self._rng = random.Random(settings.seed)
        self._lock = threading.RLock()
        self._write_lock = threading.Lock()
        now = clock()
        self.gross_grams = settings.load_grams
        self.tare_grams = 0.0
        self.unit = settings.unit
        self.stable_only = settings.stable_only
        self.auto_print: AutoPrintMode = settings.auto_print
        self.ignored_commands = 0
        self._from = self._to = settings.load_grams  # net grams before and after the change
        self._changed_at = now - settings.settle_seconds
        self._generation = 0
        self._printed_generation = 0
        self._pending_print = False
        self._next_print = now
        self._interval_started = now
        self._input = b""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # The bin -------------------------------------------------------------------------------

    def drop(self, pencils: int = 1) -> None:
        """The patient drops pencils into the bin."""
        self.put(pencils * self.settings.pencil_grams)

    def remove(self, pencils: int = 1) -> None:
        """Pencils are taken out of the bin."""
        self.put(-pencils * self.settings.pencil_grams)

    def put(self, grams: float) -> None:
        """Anything put on (positive) or taken off (negative) the pan; it settles again."""
        with self._lock:
            self._change(self.gross_grams + grams, self.tare_grams)

    def tare(self) -> None:
        """As pressing ON-ZERO: what is on the pan now weighs 0."""
        with self._lock:
            self._change(self.gross_grams, self.gross_grams)

    def _change(self, gross: float, tare: float) -> None:
        now = self.clock()
        self._from = self._mean_net(now)
        self.gross_grams, self.tare_grams = gross, tare
        self._to = gross - tare
        self._changed_at = now
        self._generation += 1

    @property
    def net_grams(self) -> float:
        """What the pan holds now, net of the tare, without noise."""
        with self._lock:
            return self.gross_grams - self.tare_grams

    def stable(self) -> bool:
        """Whether the pan has settled since the last change."""
        with self._lock:
            return self.clock() - self._changed_at >= self.settings.settle_seconds

    def _mean_net(self, now: float) -> float:
        settle = self.settings.settle_seconds
        if settle <= 0 or now - self._changed_at >= settle:
            return self._to
        progress = max(0.0, (now - self._changed_at) / settle)
        return self._from + (self._to - self._from) * progress

    # What it prints ----------------------------------------------------------------------

    def reading_line(self, legend: str = "") -> tuple[str, bool]:
        """The line it would print now and whether the reading is stable."""
        with self._lock:
            now = self.clock()
            stable = now - self._changed_at >= self.settings.settle_seconds
            mean = self._mean_net(now)
            sd = self.settings.noise_sd
            if not stable:
                sd += 0.05 * abs(self._to - self._from)  # the pan sways while it settles
            grams = mean + (self._rng.gauss(0.0, sd) if sd > 0 else 0.0)
            capacity = self.settings.capacity_grams
            if grams > capacity or grams < -capacity:
                marker = "-OL" if grams < 0 else "OL"
                return f"{marker:>12}", stable
            if self.unit == "PCS":
                value = grams / self.settings.pencil_grams
            else:
                value = grams / GRAMS_PER_UNIT[self.unit]
            weight = weight_text(value, DECIMALS[self.unit])
            try:
                return format_reading(Reading(weight, self.unit, stable, legend)), stable
            except ScaleProtocolError:  # more digits than the display has
                return f"{'OL':>12}", stable

    def mode_line(self) -> str:
        """The simulator's answer to ``?``: unit, auto-print and stable-only settings."""
        with self._lock:
            codes = (format_command(AutoPrint(self.auto_print)), "1S" if self.stable_only else "0S")
            return f"{self.unit} {codes[0]} {codes[1]}"

    def handle(self, text: str | bytes) -> list[str]:
        """Obey one command line; the lines to send back. Unknown commands are ignored."""
        try:
            command = parse_command(text)
        except ScaleProtocolError as exc:
            self.ignored_commands += 1
            log.debug("ignored: %s", exc)
            return []
        with self._lock:
            now = self.clock()
            match command:
                case Print():
                    line, stable = self.reading_line()
                    if self.stable_only and not stable:
                        self._pending_print = True
                        return []
                    return [line]
                case Tare():
                    self.tare()
                case AutoPrint(mode=mode):
                    self.auto_print = mode
                    self._next_print = now
                    self._interval_started = now
                    self._printed_generation = self._generation
                case StableOnly(on=on):
                    self.stable_only = on
                case SetUnit(unit=unit):
                    self.unit = unit
                case ModeQuery():
                    return [self.mode_line()]
                case Version():
                    return [VERSION_LINE]
        return []

    def due(self) -> list[str]:
        """The lines its auto-print (or a print waiting for stability) sends now."""
        with self._lock:
            now = self.clock()
            stable = self.stable()
            out = []
            if self._pending_print and stable:
                self._pending_print = False
                out.append(self.reading_line()[0])
            mode = self.auto_print
            if mode == "stable":
                if stable and self._printed_generation != self._generation:
                    self._printed_generation = self._generation
                    out.append(self.reading_line()[0])
            elif mode == "continuous" or isinstance(mode, int):
                period = self.settings.continuous_seconds if mode == "continuous" else mode
                if now >= self._next_print:
                    following = self._next_print + period
                    self._next_print = following if following > now else now + period
                    legend = "" if mode == "continuous" else _elapsed(now - self._interval_started)
                    line, line_stable = self.reading_line(legend)
                    if line_stable or not self.stable_only:
                        out.append(line)
            return out

    # Serving -----------------------------------------------------------------------------

    def inject(self, raw: bytes) -> None:
        """Raw bytes onto the line, as a noisy cable or a half-sent line would put them."""
        self._send_raw(raw)

    def _send(self, lines: list[str]) -> None:
        if lines:
            self._send_raw("".join(f"{line}\r\n" for line in lines).encode("ascii"))

    def _send_raw(self, data: bytes) -> None:
        if self.link is None:
            raise RuntimeError("the simulator has no link to send on")
        with self._write_lock:
            self.link.write(data)

    def _commands(self, data: bytes) -> Iterator[bytes]:
        self._input += data
        while True:
            ends = [i for i in (self._input.find(b"\r"), self._input.find(b"\n")) if i >= 0]
            if not ends:
                break
            end = min(ends)
            line, self._input = self._input[:end], self._input[end + 1 :]
            if line.strip():
                yield line
        if len(self._input) > 256:
            self._input = b""  # no command is this long: noise on the line

    def step(self, timeout: float = 0.01) -> None:
        """Read commands for up to ``timeout`` seconds, answer them, print what is due."""
        assert self.link is not None
        for command in self._commands(self.link.read(timeout)):
            self._send(self.handle(command))
        self._send(self.due())

    def serve(self, stop: threading.Event | None = None, tick: float = 0.01) -> None:
        """Serve the line until ``stop`` (or ``self.stop()``)."""
        stop = stop or self._stop
        while not stop.is_set() and not self._stop.is_set():
            try:
                self.step(tick)
            except OSError as exc:
                log.warning("the simulated balance's line failed: %s", exc)
                time.sleep(tick)

    def start(self) -> ScaleSimulator:
        """Serve in a background thread; ``stop()`` ends it."""
        self._stop.clear()
        self._thread = threading.Thread(target=self.serve, name="scale-simulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def close(self) -> None:
        self.stop()
        if self.link is not None:
            self.link.close()

    def __enter__(self) -> ScaleSimulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()


def _elapsed(seconds: float) -> str:
    s = int(seconds)
    return f"{s // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def pty_simulator(
    settings: SimulatorSettings | None = None, *, clock: Callable[[], float] = time.monotonic
) -> tuple[ScaleSimulator, str]:
    """A simulator on a fresh pty pair, and the slave path the bridge should open."""
    master, slave, path = open_pty_pair()
    return ScaleSimulator(PtyLink(master, slave), settings, clock=clock), path

"""The scale bridge: reads the Scout Pro on RS232 and posts each exercise to the clinic server.

Tapus 2008 Sec. IV: the patient moves pencils into a bin on the balance; each pencil is one
exercise. The bridge asks the balance for its weight (``P`` every ``--poll`` seconds; it also
reads whatever the balance auto-prints), turns stable weight changes into exercises by the rule
in app/devices/scale/counter.py (stable increases over the last settled baseline, rounded to
whole pencils; noise under half a pencil, tares, removals, a bin off the pan and non-gram
units count nothing) and posts them as exercise events.

Nothing lost, nothing counted twice: each exercise is first written to the spool
(app/devices/scale/spool.py) under a key ``<bridge id>-<seq>`` that is never reused, then
posted in order; it leaves the spool only when the server has answered for it (accepted or
duplicate). While the server cannot be reached (no connection, a timeout, 5xx) the events
wait in the spool and are resent with backoff; a restarted bridge resends what its spool
holds. 401/403/404 (token wrong or expired, session gone): logged and the bridge stops, exit
code 3.

No event lost to a wrong clock: events are stamped in the server's time
(app/devices/common/server_clock.py: learned from ``GET /api/time`` before the first post and
every ``clock_sync_seconds``, carried on by the monotonic clock), never by this computer's
wall clock; one counted before the server's time is known is stamped locally and restamped
(the measured offset applied) before it is posted. An event the server will not count
(rejected: before the start, while paused; or refused, 409/422) is *held* in the spool with
the server's reason, reported to ``/held-events`` for a clinician to accept or discard on the
dashboard, and leaves the spool only when the server says which.

Health (``ScaleBridge.health()``, and logged when a problem starts or ends): the scale silent,
readings unstable for too long, the server unreachable, events waiting in the spool, events
held, this computer's clock offset from the server's, the last reading. It goes to the
``on_health`` hook (``attune scale bridge``, app/devices/scale/cli.py, posts it to the
server's ``/scale-health`` for the dashboard) when a problem starts or ends and every 5 s,
well inside the 15 s after which the dashboard calls a scale missing.
"""

from __future__ import annotations

import contextlib
import logging
import termios
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import serial

from app.devices.common.health import HealthReports, health_status
from app.devices.common.held import HeldReports
from app.devices.common.poster import Answered, Fatal, Outcome, Refused, Unreachable
from app.devices.common.server_clock import ClockSyncs, ServerClock
from app.devices.common.server_reach import ReachLog, ServerReach
from app.devices.scale.bridge_settings import BridgeSettings
from app.devices.scale.counter import Decision, ExerciseCounter
from app.devices.scale.poster import ExercisePoster
from app.devices.scale.scout_pro import (
    Print,
    Reading,
    ScaleProtocolError,
    encode_command,
    parse_reading,
)
from app.devices.scale.spool import ScaleSpool

log = logging.getLogger("attune.scale.bridge")

EXIT_OK = 0
EXIT_SERIAL = 1
EXIT_REFUSED = 3
MAX_LINE_BYTES = 256
PORT_ERRORS = (serial.SerialException, OSError, ValueError, termios.error)


def _seconds(value: float) -> str:
    return f"{value:.1f} s" if value < 10 else f"{value:.0f} s"


@dataclass
class _Scale:
    """What the bridge knows of the balance, for health()."""

    started_at: float
    last_line_at: float | None = None
    lines_read: int = 0
    last_reading: Reading | None = None
    last_reading_at: float | None = None
    last_stable_at: float | None = None
    last_stable_grams: float | None = None
    malformed_lines: int = 0
    last_malformed: str | None = None
    port_error: str | None = None


@dataclass
class _Server(ServerReach):
    """What the bridge knows of the server, for health()."""

    exercise_total: int | None = None
    events_sent: int = 0
    events_held: int = 0


@dataclass
class _Warnings:
    """At most one warning per kind every ``every`` seconds; the rest are counted."""

    every: float = 5.0
    last: dict[str, float] = field(default_factory=dict)
    suppressed: dict[str, int] = field(default_factory=dict)

    def warn(self, kind: str, now: float, message: str, *args: Any) -> None:
        if now - self.last.get(kind, -1e9) >= self.every:
            skipped = self.suppressed.pop(kind, 0)
            suffix = f" ({skipped} more like it not shown)" if skipped else ""
            log.warning(message + suffix, *args)
            self.last[kind] = now
        else:
            self.suppressed[kind] = self.suppressed.get(kind, 0) + 1


class ScaleBridge:
    """Balance in, exercise events out; ``run()`` until stopped or refused by the server."""

    def __init__(
        self,
        *,
        open_port: Callable[[], Any],
        poster: ExercisePoster,
        spool: ScaleSpool,
        counter: ExerciseCounter,
        settings: BridgeSettings | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], datetime] = lambda: datetime.now(UTC),
        server_clock: ServerClock | None = None,
        on_health: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        """``server_clock``: stamp events in the server's time (``wall`` only until it is
        known). Without one, ``wall`` is trusted as the session's clock (a simulated one)."""
        self.open_port = open_port
        self.poster = poster
        self.spool = spool
        self.counter = counter
        self.settings = settings or BridgeSettings()
        self.clock = clock
        self.wall = wall
        self.server_clock = server_clock
        self.on_health = on_health
        self.exercises_counted = 0
        self.decisions: deque[Decision] = deque(maxlen=1000)
        self.fatal: Fatal | None = None
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._calibrating: int | None = None
        self.calibrated = threading.Event()
        self._scale = _Scale(started_at=clock())
        self._server = _Server()
        self._held_reports = HeldReports(spool, poster, clock=clock, log=log)
        self._warnings = _Warnings()
        self._health = HealthReports(log)
        self._lock = threading.Lock()
        self._reach = ReachLog(
            self._server, lock=self._lock, clock=clock, log=log, spool=spool, unit="event(s)"
        )
        self._clock_syncs = ClockSyncs(
            self._reach, monotonic=clock, log=log, stamped="events", learned=self._restamp
        )

    # Control -----------------------------------------------------------------------------

    def stop(self) -> None:
        """Ask run() to return; what is not yet sent stays in the spool."""
        self._stop.set()

    def calibrate(self, pencils: int) -> None:
        """Learn the pencil weight: the next settled weight of ``pencils`` in the tared bin ÷ n."""
        # Those pencils are not exercises: their weight becomes the baseline.
        if pencils < 1:
            raise ValueError("calibrate with at least one pencil")
        self.calibrated.clear()
        self._calibrating = pencils
        log.info(
            "calibrating: put %d pencil(s) into the empty, tared bin and let it settle", pencils
        )

    def run(self, stop: threading.Event | None = None) -> int:
        """Read, count and post until ``stop`` is set; returns the exit code."""
        if stop is not None:
            self._stop = stop
        pending = len(self.spool)
        log.info(
            "scale bridge %s for session %d: server %s, %.3g g per pencil, spool %s (%d waiting)",
            self.spool.bridge_id,
            self.poster.session_id,
            self.poster.server,
            self.counter.pencil_grams,
            self.spool.path,
            pending,
        )
        if pending:
            log.info("resending %d event(s) from the spool first", pending)
        try:
            port = self.open_port()
        except PORT_ERRORS as exc:
            log.error("cannot open the balance's serial port: %s", exc)
            return EXIT_SERIAL
        sender = threading.Thread(target=self._deliver, name="scale-bridge-sender", daemon=True)
        sender.start()
        try:
            self._read(port)
        finally:
            self._stop.set()
            self._wake.set()
            sender.join(timeout=30)
            with contextlib.suppress(Exception):
                port.close()
        if self.fatal is not None:
            return EXIT_REFUSED
        if self.on_health is not None and self._server.reachable:
            # Else the dashboard would keep showing the last report as if all were well.
            final = self.health()
            final["status"], final["problems"] = "warning", ["scale bridge stopped"]
            self._health_taken(self._health.send(self.on_health, final))
        return EXIT_OK

    # The balance -------------------------------------------------------------------------

    def _read(self, port: Any) -> None:
        buffer, skip, last_poll, last_health = b"", True, -1e9, -1e9
        poll = encode_command(Print())
        with contextlib.suppress(Exception):
            port.reset_input_buffer()
        while not self._stop.is_set():
            now = self.clock()
            try:
                if self.settings.poll_seconds > 0 and now - last_poll >= self.settings.poll_seconds:
                    last_poll = now
                    port.write(poll)
                data = port.read(port.in_waiting or 1)
            except PORT_ERRORS as exc:
                port = self._reopen(port, exc)
                if port is None:
                    return
                buffer, skip = b"", True
                continue
            if data:
                buffer += data
                *lines, buffer = buffer.split(b"\n")
                for line in lines:
                    if skip:
                        skip = False  # the first line after opening may have been cut
                        continue
                    self._line(line.rstrip(b"\r"), self.clock())
                if len(buffer) > MAX_LINE_BYTES:
                    self._malformed(buffer[:40], "no line end in 256 bytes", self.clock())
                    buffer, skip = b"", True
            if now - last_health >= 0.05:
                last_health = now
                self._watch(now)

    def _reopen(self, port: Any, error: Exception) -> Any:
        with self._lock:
            self._scale.port_error = str(error)
        log.error("the balance's serial port failed: %s; reopening", error)
        with contextlib.suppress(Exception):
            port.close()
        while not self._stop.wait(self.settings.reopen_seconds):
            try:
                port = self.open_port()
            except PORT_ERRORS as exc:
                self._warnings.warn("reopen", self.clock(), "cannot reopen the port: %s", exc)
                continue
            with self._lock:
                self._scale.port_error = None
            log.info("the balance's serial port is open again")
            return port
        return None

    def _malformed(self, raw: bytes | str, why: str, now: float) -> None:
        with self._lock:
            self._scale.malformed_lines += 1
            self._scale.last_malformed = why
        self._warnings.warn("malformed", now, "ignored a line from the balance: %s", why)

    def _line(self, raw: bytes, now: float) -> None:
        with self._lock:
            self._scale.last_line_at = now
            self._scale.lines_read += 1
        try:
            reading = parse_reading(raw)
        except ScaleProtocolError as exc:
            self._malformed(raw, str(exc), now)
            return
        with self._lock:
            self._scale.last_reading, self._scale.last_reading_at = reading, now
            if reading.stable:
                self._scale.last_stable_at = now
                if reading.grams is not None:
                    self._scale.last_stable_grams = round(reading.grams, 2)
        if self._calibrating is not None:
            self._calibrate_on(reading, now)
            return
        decision = self.counter.feed(reading, now)
        if decision is not None:
            self._decided(decision)

    def _calibrate_on(self, reading: Reading, now: float) -> None:
        pencils = self._calibrating
        assert pencils is not None
        settled = self.counter.settle(reading, now)
        if settled is None:
            return
        if settled < 1.0 * pencils:  # no pencil weighs under a gram: the bin is still empty
            log.info(
                "calibrating: the bin holds %.2f g; waiting for %d pencil(s)", settled, pencils
            )
            return
        grams = self.counter.calibrate(settled, pencils)
        self.spool.note(baseline_grams=settled, pencil_grams=grams)
        self._calibrating = None
        self.calibrated.set()
        log.info("calibrated: %.3f g per pencil (%.2f g / %d)", grams, settled, pencils)

    def _decided(self, decision: Decision) -> None:
        text = decision.describe(self.counter.pencil_grams)
        if decision.kind == "counted":
            at, clock = self._stamp()
            event = self.spool.add(
                occurred_at=at, count=decision.pencils, weight_grams=decision.grams, clock=clock
            )
            self.exercises_counted += decision.pencils
            log.info("%s (event %s)", text, event["id"])
            self._wake.set()
        else:
            if decision.kind in ("unit_ignored", "too_many", "off_pan"):
                log.warning(text)
            elif decision.kind == "noise":
                log.debug(text)
            else:
                log.info(text)
            after = decision.baseline_after
            if after is not None and after != decision.baseline_before:
                self.spool.note(baseline_grams=after)
        self.decisions.append(decision)

    def _stamp(self) -> tuple[datetime, str]:
        """Now, in the server's time if known: (time, which clock stamped it)."""
        if self.server_clock is None:
            return self.wall(), "server"
        now = self.server_clock.now()
        return (now, "server") if now is not None else (self.wall(), "local")

    # The server --------------------------------------------------------------------------

    def _sync_clock(self) -> bool:
        """Learn the server's clock when due; False while it has never been learned."""
        if self.server_clock is None:
            return True
        return self._clock_syncs.when_due(
            self.server_clock,
            self.poster.client,
            every_seconds=self.settings.clock_sync_seconds,
            retry_seconds=self.settings.max_retry_seconds,
        )

    def _restamp(self, clock: ServerClock) -> None:
        """Events stamped before the server's time was known, in the server's time now."""
        for event in self.spool.unstamped():
            at = clock.from_wall(datetime.fromisoformat(event["occurred_at"]))
            assert at is not None
            self.spool.restamp(event["id"], at)

    def _deliver(self) -> None:
        backoff = self.settings.retry_seconds
        while not self._stop.is_set():
            self._wake.clear()
            if self._health.due.is_set():
                self._report_health()
            if not self._sync_clock():
                if self._stop.wait(backoff):
                    return
                backoff = min(backoff * 2, self.settings.max_retry_seconds)
                continue
            self._report_held()
            batch = self.spool.pending(self.settings.batch_size)
            if not batch:
                if self._health.told_pending:
                    self._report_health()  # the last report said events wait: none do now
                self._wake.wait(0.5)
                continue
            if self._send(batch):
                backoff = self.settings.retry_seconds
                continue
            if self.fatal is not None:
                return
            self._stop.wait(backoff)
            backoff = min(backoff * 2, self.settings.max_retry_seconds)

    def _send(self, batch: list[dict[str, Any]]) -> bool:
        """Post a batch and act on the answer; False when it is to be tried again later."""
        outcome: Outcome = self.poster.post(batch)
        if isinstance(outcome, Answered):
            self._reach.answered()
            if outcome.exercise_total is not None:
                with self._lock:
                    self._server.exercise_total = outcome.exercise_total
            for key, status, reason in outcome.results:
                if status in ("accepted", "duplicate"):
                    # A duplicate answers a post whose first answer was lost: not yet counted.
                    self.spool.settle([(key, status, reason)])
                    with self._lock:
                        self._server.events_sent += 1
                    if status == "duplicate":
                        log.info("event %s: the server had it already (duplicate)", key)
                else:
                    self._held(key, reason or "rejected")
            return True
        if isinstance(outcome, Unreachable):
            self._reach.failed(outcome.reason)
            return False
        if isinstance(outcome, Refused):
            self._reach.answered()
            if len(batch) > 1:
                # One bad event refuses the whole request: find it by sending one at a time.
                return all(self._send([event]) for event in batch)
            self._held(batch[0]["id"], f"HTTP {outcome.status}: {outcome.reason}")
            return True
        self.fatal = outcome
        self._reach.refused(outcome, token="scale")
        self._stop.set()
        return False

    def _held(self, key: str, reason: str) -> None:
        """An event the server will not count: kept in the spool for a clinician to decide."""
        log.warning(
            "event %s not counted by the server (%s); held in the spool for a clinician "
            "to accept or discard on the dashboard",
            key,
            reason,
        )
        self.spool.hold(key, reason)
        with self._lock:
            self._server.events_held += 1
            self._held_reports.soon()
        self._wake.set()

    def _held_report(self) -> list[dict[str, Any]]:
        """The held events as the server's /held-events takes them, with a better time."""
        report = []
        for event, reason in self.spool.held():
            estimate = None
            if self.server_clock is not None and self.spool.clock_of(event["id"]) != "server":
                # Stamped by this computer's clock (an older bridge's): corrected by the offset.
                estimate = self.server_clock.from_wall(datetime.fromisoformat(event["occurred_at"]))
            report.append(
                {
                    **event,
                    "reason": reason[:300],
                    "estimated_at": None if estimate is None else estimate.isoformat(),
                }
            )
        return report

    def _report_held(self) -> None:
        """Tell the server which events are held; let go of those a clinician has decided."""
        self._held_reports.report(
            self._held_report, every_seconds=self.settings.held_report_seconds
        )

    # Health ------------------------------------------------------------------------------

    def _problems_now(self, now: float) -> dict[str, str]:
        s, scale, server = self.settings, self._scale, self._server
        heard = scale.last_line_at if scale.last_line_at is not None else scale.started_at
        stable = scale.last_stable_at if scale.last_stable_at is not None else scale.started_at
        reading = scale.last_reading
        problems = {}
        if scale.port_error:
            problems["port"] = f"serial port failed: {scale.port_error}"
        if now - heard > s.silent_seconds:
            problems["silent"] = f"scale silent for {_seconds(now - heard)}"
        if reading is not None and not reading.stable and now - stable > s.unstable_seconds:
            problems["unstable"] = f"scale unstable for {_seconds(now - stable)}"
        if reading is not None and reading.grams is None:
            problems["unit"] = f"scale in {reading.unit}: set it to grams (0M)"
        if server.reachable is False and server.unreachable_since is not None:
            down = now - server.unreachable_since
            problems["server"] = f"server unreachable for {_seconds(down)}: {server.last_error}"
        held = self.spool.held()
        if held:
            problems["held"] = (
                f"{len(held)} event(s) the server did not count, held for a clinician to "
                f"accept or discard (the last: {held[-1][1]})"
            )
        return problems

    def health(self) -> dict[str, Any]:
        """The bridge's state for the clinic's dashboard and its own log."""
        now = self.clock()
        with self._lock:
            scale, server = self._scale, self._server
            problems = self._problems_now(now)
            heard = scale.last_line_at if scale.last_line_at is not None else scale.started_at
            stable = scale.last_stable_at if scale.last_stable_at is not None else scale.started_at
            reading = scale.last_reading
            unstable = now - stable if reading is not None and not reading.stable else 0.0
            down = now - server.unreachable_since if server.unreachable_since is not None else 0
            last = None
            if reading is not None:
                last = {
                    "weight": str(reading.weight),
                    "unit": reading.unit,
                    "stable": reading.stable,
                    "legend": reading.legend,
                    "age_seconds": round(now - (scale.last_reading_at or now), 3),
                }
            return {
                **health_status(problems, errors={"port", "silent", "unit"}),
                "bridge_id": self.spool.bridge_id,
                "session_id": self.poster.session_id,
                "scale": {
                    "lines_read": scale.lines_read,
                    "silent_seconds": round(now - heard, 3),
                    "unstable_seconds": round(unstable, 3),
                    "last_reading": last,
                    "last_stable_grams": scale.last_stable_grams,
                    "seconds_since_reading": None
                    if scale.last_reading_at is None
                    else round(now - scale.last_reading_at, 3),
                    "malformed_lines": scale.malformed_lines,
                    "last_malformed": scale.last_malformed,
                },
                "server": {
                    "url": self.poster.server,
                    "reachable": server.reachable,
                    "unreachable_seconds": round(down, 3),
                    "last_error": server.last_error,
                    "exercise_total": server.exercise_total,
                    "events_accepted": server.events_sent,
                    "events_held": server.events_held,
                    "clock": None if self.server_clock is None else self.server_clock.describe(),
                },
                "spool": self.spool.describe(),
                "counting": {
                    "pencil_grams": self.counter.pencil_grams,
                    "baseline_grams": self.counter.baseline,
                    "exercises_counted": self.exercises_counted,
                    "calibrating": self._calibrating,
                },
            }

    def _watch(self, now: float) -> None:
        """Log each problem when it starts and when it ends; have the health sent then too."""
        with self._lock:
            problems = self._problems_now(now)
        if self._health.watch(problems, now, every_seconds=self.settings.health_every_seconds):
            self._wake.set()

    def _report_health(self) -> None:
        """Call the health hook (from the sender thread: a slow server never stalls reading)."""
        self._health_taken(self._health.report(self.on_health, self.health))

    def delivered(self) -> bool:
        """Every event counted so far has been answered for, and the dashboard told so."""
        # Told before the session ends: after it, the scale token can no longer tell it.
        return len(self.spool) == 0 and self._health.told_pending == 0

    def _health_taken(self, taken: Any) -> None:
        """Warn (at most every 5 s) when the server did not take a health report."""
        if taken is False:
            why = getattr(self.poster, "health_error", None)
            self._warnings.warn("health", self.clock(), "health report not taken: %s", why)

    def close(self) -> None:
        """Close the spool (rewritten with what is pending) and the server connection."""
        self.spool.close()
        self.poster.close()

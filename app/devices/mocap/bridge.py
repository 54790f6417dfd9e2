"""The motion-capture bridge: frames from a capture system posted to a session in pose batches.

Mitsunaga 2008 Sec. III-A: the capture system gives the person's and the robot's forehead at
60 Hz; the server scores each behaviour from them (app/adaptation/pose.py). The bridge reads
frames from its source (app/devices/mocap/sources.py: a replay file, a Lab Streaming Layer
stream, a simulation), stamps each in the server's time and posts them in batches of
``batch_seconds`` of capture.

No frame lost or counted twice: each batch is written to the spool (app/devices/mocap/spool.py)
under a key ``<bridge id>-<seq>`` that is never reused and that is its ``batch_id``, posted in
order, and leaves the spool only when the server has answered for it (accepted, duplicate,
or rejected: the session was paused or has ended). While the server cannot be reached the
batches wait and are resent with backoff; a restarted bridge resends what its spool holds.
A behaviour stays open for its frames LATE_SECONDS after its end (docs/mitsunaga.md,
"Timing"): frames delivered later are refused as late, and the health says so.

No refused frame silently lost: frames the server refused for their time (late, ahead of its
clock) and batches it refused outright (409/422) are *held* in the spool with the reason,
reported to ``/held-frames`` and listed on the dashboard until a clinician discards them
(app/sessions/held.py says why frames cannot be counted later). Frames refused for what they
are (NaN, a jump) or for the session's state (before the start, while paused) are expected
and only counted in the health.

No frame lost to a wrong clock: stamps are the server's time (ServerClock, learned before
the first frame is read and every ``clock_sync_seconds``, carried on by the monotonic clock),
never this computer's wall clock; the bridge reads no frame before it knows the server's
time (an LSL inlet keeps six minutes meanwhile, a replay waits).

Health (``health()``, logged when a problem starts or ends, sent to the dashboard
(``/mocap-health``) and written to ``--health-file`` every ``health_every_seconds``): the
source silent, the server unreachable, batches waiting or held, frames the server refused and
why, this computer's clock offset from the server's.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from app.adaptation.pose import LATE_SECONDS
from app.devices.common.health import HealthReports, health_status
from app.devices.common.held import HeldReports
from app.devices.common.poster import Fatal, Refused, Unreachable
from app.devices.common.server_clock import ClockSyncs, ServerClock
from app.devices.common.server_reach import ReachLog, ServerReach
from app.devices.mocap.bridge_settings import BridgeSettings
from app.devices.mocap.poster import BatchAnswered, PosePoster
from app.devices.mocap.sources import FrameSource, SourceError, Stamped
from app.devices.mocap.spool import MocapSpool

log = logging.getLogger("attune.mocap.bridge")

EXIT_OK = 0
EXIT_SOURCE = 1
EXIT_REFUSED = 3
# The server's reasons for frames refused for their time (app/sessions/mocap.py): held.
HELD_REASONS = ("late", "ahead of the server's clock")


@dataclass
class _Counts(ServerReach):
    """What the bridge has done, for health()."""

    frames_read: int = 0
    last_frame_at: float | None = None
    batches_sent: int = 0
    batches_rejected: int = 0
    samples_accepted: int = 0
    samples_rejected: int = 0
    reasons: Counter[str] = field(default_factory=Counter)
    last_rejection: str | None = None
    source_error: str | None = None


def _reason_kind(reason: str) -> str:
    """A refusal's kind for counting: its words up to the first colon ('late', 'gap')."""
    return reason.split(":", 1)[0][:60]


class MocapBridge:
    """Frames in, pose batches out; ``run()`` until the source ends, it is stopped, or the
    server refuses the token."""

    def __init__(
        self,
        *,
        source: FrameSource,
        poster: PosePoster,
        spool: MocapSpool,
        server_clock: ServerClock,
        settings: BridgeSettings | None = None,
        clock: Callable[[], float] = time.monotonic,
        on_health: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        self.source = source
        self.poster = poster
        self.spool = spool
        self.server_clock = server_clock
        self.settings = settings or BridgeSettings()
        self.clock = clock
        self.on_health = on_health
        self.fatal: Fatal | None = None
        self.ended = threading.Event()  # the source has ended and everything was spooled
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._synced = threading.Event()
        self._buffer: list[Stamped] = []
        self._buffer_since: float | None = None
        self._counts = _Counts()
        self._started = clock()
        self._health = HealthReports(log)
        self._held_reports = HeldReports(spool, poster, clock=clock, log=log)
        self._lock = threading.Lock()
        self._reach = ReachLog(
            self._counts, lock=self._lock, clock=clock, log=log, spool=spool, unit="batch(es)"
        )
        # Frames are read once the server's time is known (run() waits for it).
        self._clock_syncs = ClockSyncs(
            self._reach,
            monotonic=clock,
            log=log,
            stamped="frames",
            learned=lambda _clock: self._synced.set(),
        )

    # Control -----------------------------------------------------------------------------

    def stop(self) -> None:
        """Ask run() to return; what is not yet sent stays in the spool."""
        self._stop.set()

    def delivered(self, frames: int | None = None) -> bool:
        """Everything read so far (at least ``frames`` frames) is spooled and the server has
        answered for it."""
        with self._lock:
            read = frames is None or self._counts.frames_read >= frames
            sent = not self._buffer and len(self.spool) == 0
        # And the dashboard told so: after the session's end the token can no longer tell it.
        return read and sent and self._health.told_pending == 0

    def run(self, stop: threading.Event | None = None) -> int:
        """Read, batch and post until stopped or the source ends; returns the exit code."""
        if stop is not None:
            self._stop = stop
        pending = len(self.spool)
        log.info(
            "motion-capture bridge %s for session %d: %s %s, server %s, spool %s (%d waiting)",
            self.spool.bridge_id,
            self.poster.session_id,
            self.source.kind,
            self.source.name,
            self.poster.server,
            self.spool.path,
            pending,
        )
        sender = threading.Thread(target=self._deliver, name="mocap-bridge-sender", daemon=True)
        sender.start()
        code = EXIT_OK
        try:
            code = self._read()
            if code == EXIT_OK and self.ended.is_set():
                # The source has ended: done once the server has answered for every batch.
                while not self._stop.is_set() and len(self.spool):
                    self._wake.set()
                    self._stop.wait(0.02)
        finally:
            self._stop.set()
            self._wake.set()
            sender.join(timeout=30)
            # Refused at the session's end or not: the token still reads what a clinician
            # decided of the held frames for a day after it (app/sessions/tokens.py).
            self._held_reports.settle_decided()
            self._report_health()
        if self.fatal is not None:
            return EXIT_REFUSED
        return code

    # Reading -----------------------------------------------------------------------------

    def _read(self) -> int:
        while not self._synced.is_set():
            if self._stop.wait(0.02):
                return EXIT_OK
        last_watch = -1e9
        while not self._stop.is_set():
            try:
                frames = self.source.read(self.server_clock)
            except SourceError as exc:
                log.error("the frame source failed: %s", exc)
                with self._lock:
                    self._counts.source_error = str(exc)
                return EXIT_SOURCE
            now = self.clock()
            if frames is None:
                self._spool_buffer(everything=True)
                self.ended.set()
                read = self._counts.frames_read
                log.info("the %s has ended: %d frames read", self.source.kind, read)
                return EXIT_OK
            if frames:
                with self._lock:
                    self._counts.frames_read += len(frames)
                    self._counts.last_frame_at = now
                    if not self._buffer:
                        self._buffer_since = now
                    self._buffer.extend(frames)
            self._spool_buffer(everything=False)
            if now - last_watch >= 0.05:
                last_watch = now
                self._watch(now)
        self._spool_buffer(everything=True)
        return EXIT_OK

    def _spool_buffer(self, *, everything: bool) -> None:
        """Spool every full batch in the buffer, and the partial one when it is old enough."""
        s = self.settings
        while True:
            # Under the lock until spooled: delivered() never sees a batch in neither place.
            with self._lock:
                if not self._buffer:
                    return
                first = self._buffer[0][0]
                size = 0
                while (
                    size < len(self._buffer)
                    and size < s.max_frames
                    and (self._buffer[size][0] - first).total_seconds() < s.batch_seconds
                ):
                    size += 1
                full = size < len(self._buffer)
                old = (
                    self._buffer_since is not None
                    and self.clock() - self._buffer_since >= s.flush_seconds
                )
                if not (full or everything or old):
                    return
                batch, self._buffer = self._buffer[:size], self._buffer[size:]
                self._buffer_since = self.clock() if self._buffer else None
                self.spool.add(occurred_at=batch[0][0], samples=[f.sample(at) for at, f in batch])
            self._wake.set()

    # The server --------------------------------------------------------------------------

    def _sync_clock(self) -> bool:
        """Learn the server's clock when due; False while it has never been learned."""
        return self._clock_syncs.when_due(
            self.server_clock,
            self.poster.client,
            every_seconds=self.settings.clock_sync_seconds,
            retry_seconds=self.settings.max_retry_seconds,
        )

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
            self._held_reports.report(
                self._held_report, every_seconds=self.settings.held_report_seconds
            )
            batch = self.spool.pending(1)
            if not batch:
                if self._health.told_pending:
                    self._report_health()  # the last report said batches wait: none do now
                self._wake.wait(0.5)
                continue
            if self._send(batch[0]):
                backoff = self.settings.retry_seconds
                continue
            if self.fatal is not None:
                return
            self._stop.wait(backoff)
            backoff = min(backoff * 2, self.settings.max_retry_seconds)

    def _send(self, batch: dict[str, Any]) -> bool:
        """Post a batch and act on the answer; False when it is to be tried again later."""
        outcome = self.poster.post_batch(batch)
        key = batch["id"]
        if isinstance(outcome, BatchAnswered):
            self._reach.answered()
            result = outcome.result
            self.spool.settle([(key, outcome.status, result.get("reason"))])
            with self._lock:
                c = self._counts
                if outcome.status == "rejected":
                    c.batches_rejected += 1
                    c.last_rejection = f"batch {key}: {result.get('reason')}"
                else:
                    c.batches_sent += 1
                # A duplicate is the server's answer to a post whose first answer was lost
                # (a timeout): the bridge has not counted its frames yet.
                if outcome.status in ("accepted", "duplicate"):
                    c.samples_accepted += int(result["accepted"])
                    for problem in result["rejected"]:
                        c.samples_rejected += 1
                        c.reasons[_reason_kind(problem["reason"])] += 1
                        c.last_rejection = problem["reason"]
            if outcome.status in ("accepted", "duplicate"):
                self._hold_refused(batch, result["rejected"])
            if outcome.status == "rejected":
                log.warning("batch %s not used by the server: %s", key, result.get("reason"))
            elif result.get("rejected"):
                log.info(
                    "batch %s: %d of %d frames refused (%s)",
                    key,
                    len(result["rejected"]),
                    result["received"],
                    result["rejected"][-1]["reason"],
                )
            return True
        if isinstance(outcome, Unreachable):
            self._reach.failed(outcome.reason)
            return False
        if isinstance(outcome, Refused):
            # The batch can never be stored (a batch_id reused with other frames, a body the
            # server's schema refuses): held for a clinician, with the reason.
            self._reach.answered()
            reason = f"HTTP {outcome.status}: {outcome.reason}"
            with self._lock:
                self._counts.batches_rejected += 1
                self._counts.last_rejection = f"batch {key}: {reason}"
            self._hold(key, reason)
            return True
        self.fatal = outcome
        self._reach.refused(outcome, token="mocap")
        self._stop.set()
        return False

    def _hold_refused(self, batch: dict[str, Any], rejected: list[dict[str, Any]]) -> None:
        """Keep the frames of an answered batch refused for their time, one batch per reason."""
        runs: dict[str, list[dict[str, Any]]] = {}
        for problem in rejected:
            if problem["reason"].startswith(HELD_REASONS):
                runs.setdefault(problem["reason"], []).append(batch["samples"][problem["index"]])
        for reason, samples in runs.items():
            first = datetime.fromisoformat(samples[0]["t"])
            kept = self.spool.add(occurred_at=first, samples=samples)
            self._hold(kept["id"], f"{len(samples)} frame(s) of batch {batch['id']}: {reason}")

    def _hold(self, key: str, reason: str) -> None:
        """Frames the server will not use: kept in the spool for a clinician to decide."""
        log.warning("frames %s held in the spool for a clinician (%s)", key, reason)
        self.spool.hold(key, reason)
        self._held_reports.soon()
        self._wake.set()

    def _held_report(self) -> list[dict[str, Any]]:
        """The held frames as the server's /held-frames takes them: a summary of each batch."""
        return [
            {
                "id": batch["id"],
                "occurred_at": batch["samples"][0]["t"],
                "last_at": batch["samples"][-1]["t"],
                "frames": len(batch["samples"]),
                "reason": reason[:300],
            }
            for batch, reason in self.spool.held()
        ]

    # Health ------------------------------------------------------------------------------

    def _problems_now(self, now: float) -> dict[str, str]:
        c = self._counts
        problems = {}
        heard = c.last_frame_at if c.last_frame_at is not None else self._started
        if c.source_error:
            problems["source"] = f"frame source failed: {c.source_error}"
        elif (
            not self.ended.is_set()
            and self._synced.is_set()
            and now - heard > self.settings.silent_seconds
        ):
            problems["silent"] = f"no frame for {now - heard:.1f} s"
        if c.reachable is False and c.unreachable_since is not None:
            problems["server"] = (
                f"server unreachable for {now - c.unreachable_since:.1f} s: {c.last_error}"
            )
        oldest = self.spool.pending(1)
        if oldest and self.server_clock.synced:
            waited = self.server_clock.now() - datetime.fromisoformat(oldest[0]["occurred_at"])
            if waited.total_seconds() > LATE_SECONDS + self.settings.batch_seconds:
                problems["late"] = (
                    f"frames waiting {waited.total_seconds():.0f} s: the server takes frames "
                    f"until {LATE_SECONDS:g} s after their behaviour's end, these will be late"
                )
        if c.samples_rejected:
            kinds = ", ".join(f"{n} {kind}" for kind, n in c.reasons.most_common(3))
            problems["refused"] = f"{c.samples_rejected} frame(s) refused by the server ({kinds})"
        held = self.spool.held()
        if held:
            frames = sum(len(batch["samples"]) for batch, _ in held)
            problems["held"] = (
                f"{frames} frame(s) in {len(held)} batch(es) held for a clinician to discard "
                f"(the last: {held[-1][1]})"
            )
        return problems

    def health(self) -> dict[str, Any]:
        """The bridge's state, for its log and its health file."""
        now = self.clock()
        with self._lock:
            c = self._counts
            problems = self._problems_now(now)
            return {
                **health_status(problems, errors={"source", "silent"}),
                "bridge_id": self.spool.bridge_id,
                "session_id": self.poster.session_id,
                "source": {
                    "kind": self.source.kind,
                    "name": self.source.name,
                    "frames_read": c.frames_read,
                    "seconds_since_frame": None
                    if c.last_frame_at is None
                    else round(now - c.last_frame_at, 3),
                    "ended": self.ended.is_set(),
                },
                "server": {
                    "url": self.poster.server,
                    "reachable": c.reachable,
                    "unreachable_seconds": 0.0
                    if c.unreachable_since is None
                    else round(now - c.unreachable_since, 3),
                    "last_error": c.last_error,
                    "batches_sent": c.batches_sent,
                    "batches_rejected": c.batches_rejected,
                    "samples_accepted": c.samples_accepted,
                    "samples_rejected": c.samples_rejected,
                    "rejected_by_reason": dict(c.reasons),
                    "last_rejection": c.last_rejection,
                    "clock": self.server_clock.describe(),
                },
                "spool": self.spool.describe(),
            }

    def _watch(self, now: float) -> None:
        """Log each problem when it starts and when it ends; have the health sent then too."""
        with self._lock:
            problems = self._problems_now(now)
        if self._health.watch(problems, now, every_seconds=self.settings.health_every_seconds):
            self._wake.set()

    def _report_health(self) -> None:
        """Call the health hook (from the sender thread: a slow server never stalls reading)."""
        self._health.report(self.on_health, self.health)

    def close(self) -> None:
        """Close the spool (rewritten with what is pending), the source and the connection."""
        with contextlib.suppress(Exception):
            self.source.close()
        self.spool.close()
        self.poster.close()


def health_file_writer(path: str | os.PathLike[str]) -> Callable[[dict[str, Any]], None]:
    """A health hook writing the health as JSON to ``path``, replaced atomically each time."""
    target = Path(path)

    def write(health: dict[str, Any]) -> None:
        temporary = target.with_name(f".{target.name}.tmp")
        temporary.write_text(json.dumps(health, indent=2) + "\n", encoding="utf-8")
        os.replace(temporary, target)

    return write

"""The closed loop's scale: a simulated Scout Pro on a pty, read by the real bridge, and its bin.

The balance's settling time and the bridge's poll and hold times are the settings' session
seconds divided by the speed, so that pencils still settle one by one or in small groups. The
bridge counts round(Δ / pencil) per settled increase and refuses more than ``max_pencils`` at
once (not a patient's exercise): the rig never lets more pencils than that wait uncounted in
the bin, as a time-compressed pan could otherwise collect, and empties a full bin as a
therapist would. While the session is paused the bridge holds what it counted until the
session runs again (``RestingPoster``), so a pencil that fell just before a pause is counted,
not refused: also one whose post the pause overtook (the session still ran when the poster
looked), which the server refuses as paused and the poster posts again once it runs.
"""

from __future__ import annotations

import logging
import shutil
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.devices.closed_loop.clock import SessionClock
from app.devices.closed_loop.settings import ClosedLoopError, LoopSettings
from app.devices.common.poster import Answered, Outcome
from app.devices.common.serial_port import open_port
from app.devices.common.serial_settings import SerialSettings
from app.devices.common.session_status import ENDED
from app.devices.scale.bridge import BridgeSettings, ScaleBridge
from app.devices.scale.counter import CounterSettings, ExerciseCounter
from app.devices.scale.poster import ExercisePoster
from app.devices.scale.simulator import ScaleSimulator, SimulatorSettings, pty_simulator
from app.devices.scale.spool import ScaleSpool

log = logging.getLogger("attune.simulate")

CAPACITY_GRAMS = 6200.0
"""The simulated balance's capacity (a Scout Pro SPX6201): 800 pencils of 7.5 g."""
BIN_FULL = 0.9
"""The bin is emptied when the next pencil would take it past this share of the capacity."""
PAUSED = "not counted: the session is paused"
"""The server's reason for an exercise event it did not count because the session is paused."""


class SessionEnded(Exception):
    """The clinic ended the session while the patient played it (its scale token expired)."""


class RestingPoster(ExercisePoster):
    """The bridge's poster in the closed loop: it posts nothing while the session is paused."""

    def __init__(
        self, *args: Any, status: Callable[[], str], stop: threading.Event, **options: Any
    ) -> None:
        super().__init__(*args, **options)
        self._status = status
        self._stop = stop
        self.resting = threading.Event()

    def post(self, events: list[dict[str, Any]]) -> Outcome:
        """Post once the session runs; what a pause refused meanwhile, again once it runs."""
        results: dict[str, tuple[str, str, str | None]] = {}
        while True:
            self._rest()
            outcome = super().post(events)
            if not isinstance(outcome, Answered):
                return outcome  # the bridge sends the batch again: the counted are duplicates
            results.update((result[0], result) for result in outcome.results)
            # The clinician paused between the look and the post: the patient dropped these
            # before resting. The server claimed no key for them, so they count once later.
            paused = {
                key
                for key, status, reason in outcome.results
                if status == "rejected" and reason == PAUSED
            }
            if not paused or self._stop.is_set():
                return Answered(list(results.values()), outcome.exercise_total)
            events = [event for event in events if event["id"] in paused]

    def _rest(self) -> None:
        """Wait while the session is paused (or until the bridge stops)."""
        try:
            while not self._stop.is_set() and self._status() == "paused":
                self.resting.set()
                self._stop.wait(0.02)
        except ClosedLoopError:
            pass  # the post says what is wrong with the server
        finally:
            self.resting.clear()


class ScaleRig:
    """The simulated balance with the bin, and the bridge that reads it and posts its pencils."""

    def __init__(
        self,
        *,
        server: str,
        session_id: int,
        scale_token: str,
        pencil_grams: float,
        settings: LoopSettings,
        status: Callable[[], str],
    ) -> None:
        self.server = server
        self.session_id = session_id
        self.scale_token = scale_token
        self.pencil_grams = pencil_grams
        self.settings = settings
        self.status = status
        self.pencils = 0
        self.in_bin = 0
        self.simulator: ScaleSimulator | None = None
        self.bridge: ScaleBridge | None = None
        self.poster: RestingPoster | None = None
        self.serial_port = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._exit: int | None = None
        self._spool_dir: Path | None = None

    def start(self, clock: SessionClock) -> None:
        """Start the balance on a pty and the bridge on it; wait until it weighs the empty bin."""
        s = self.settings
        simulator, path = pty_simulator(
            SimulatorSettings(
                pencil_grams=self.pencil_grams,
                noise_sd=s.noise_sd,
                settle_seconds=s.wall(s.settle_seconds),
                capacity_grams=CAPACITY_GRAMS,
                seed=s.noise_seed,
            )
        )
        self.simulator, self.serial_port = simulator.start(), path
        self._spool_dir = Path(tempfile.mkdtemp(prefix="attune-closed-loop-"))
        spool = ScaleSpool(
            self._spool_dir / f"scale-spool-session-{self.session_id}.jsonl",
            session_id=self.session_id,
        )
        poll = s.wall(s.poll_seconds)
        self.poster = poster = RestingPoster(
            self.server, self.session_id, self.scale_token, status=self.status, stop=self._stop
        )
        # The bridge knows the pencil weight, as after `attune scale bridge --calibrate N`.
        counter = ExerciseCounter(
            CounterSettings(
                pencil_grams=self.pencil_grams,
                stable_readings=s.stable_readings,
                hold_seconds=s.wall(s.hold_seconds),
                max_pencils_per_step=s.max_pencils,
            )
        )
        line = SerialSettings(timeout=poll)
        self.bridge = bridge = ScaleBridge(
            open_port=lambda: open_port(path, line),
            poster=poster,
            spool=spool,
            counter=counter,
            settings=BridgeSettings(poll_seconds=poll, retry_seconds=0.2, max_retry_seconds=5.0),
            wall=clock.now,
            on_health=poster.post_health,
        )

        def run() -> None:
            self._exit = bridge.run(self._stop)

        self._thread = threading.Thread(target=run, name="closed-loop-bridge", daemon=True)
        self._thread.start()
        # The first settled weight is the baseline: the empty bin, before any pencil.
        deadline = time.monotonic() + 10
        while bridge.counter.baseline is None:
            if not self._thread.is_alive():
                raise ClosedLoopError(f"the scale bridge stopped (exit {self._exit})")
            if time.monotonic() > deadline:
                raise ClosedLoopError("the scale bridge did not settle on the empty bin in 10 s")
            time.sleep(0.002)

    def stop(self) -> None:
        """Stop the bridge and the balance; the spool goes with them."""
        bridge = self.bridge
        if bridge is not None:
            # The session is over (its scale token expired): no last health report to send.
            bridge.on_health = None
            self._stop.set()
            if self._thread is not None:
                self._thread.join(timeout=30)
            bridge.close()
        if self.simulator is not None:
            self.simulator.close()
        if self._spool_dir is not None:
            shutil.rmtree(self._spool_dir, ignore_errors=True)

    @property
    def uncounted(self) -> int:
        """Pencils in the bin the bridge has not counted yet."""
        assert self.bridge is not None
        return self.pencils - self.bridge.exercises_counted

    def wait(self, done: Callable[[], bool], timeout: float) -> bool:
        """Wait until ``done()``; False after ``timeout`` wall seconds, not counting a pause."""
        deadline = time.monotonic() + timeout
        while not done():
            bridge = self.bridge
            if bridge is not None and bridge.fatal is not None:
                fatal = bridge.fatal
                if fatal.status == 401 and self.status() in ENDED:
                    raise SessionEnded  # its scale token expired with it
                raise ClosedLoopError(
                    f"the server refused the scale bridge (HTTP {fatal.status}: {fatal.reason})"
                )
            if self.poster is not None and self.poster.resting.is_set():
                deadline = time.monotonic() + timeout  # a paused session takes no delivery time
            if time.monotonic() > deadline:
                return False
            time.sleep(0.001)
        return True

    @property
    def count_timeout(self) -> float:
        """Wall seconds the pan and the bridge may take to count what is in the bin."""
        s = self.settings
        return 2.0 + 10 * s.wall(s.counting_seconds + s.poll_seconds * s.stable_readings)

    def _empty_bin(self) -> None:
        """Take every pencil out, as a therapist empties a full bin: the bridge re-baselines."""
        assert self.simulator is not None and self.bridge is not None
        if not self.wait(lambda: self.uncounted <= 0, self.count_timeout):
            log.warning("the bridge has not counted the bin's %d pencils", self.pencils)
        self.simulator.remove(self.in_bin)
        log.info("the bin is full: %d pencils taken out", self.in_bin)
        self.in_bin = 0
        half = self.pencil_grams / 2
        counter = self.bridge.counter
        if not self.wait(
            lambda: counter.baseline is not None and abs(counter.baseline) < half,
            self.count_timeout,
        ):
            log.warning("the bridge has not seen the bin emptied")

    def drop(self, *, counted_first: bool) -> None:
        """One pencil into the bin; never more than max_pencils waiting to be counted.

        ``counted_first``: time enough has passed since the last pencil for the pan to settle
        and the bridge to count (a stepped clock jumps there): wait until it has.
        """
        s = self.settings
        assert self.simulator is not None
        if (self.in_bin + 1) * self.pencil_grams > BIN_FULL * CAPACITY_GRAMS:
            self._empty_bin()
        if counted_first and not self.wait(lambda: self.uncounted <= 0, self.count_timeout):
            log.warning("the bridge has not counted the bin's %d pencils", self.pencils)
        if self.uncounted >= s.max_pencils and not self.wait(
            lambda: self.uncounted < s.max_pencils, self.count_timeout
        ):
            log.warning(
                "%d pencils uncounted: the bridge counts no more than %d at once",
                self.uncounted,
                s.max_pencils,
            )
        self.simulator.drop()
        self.pencils += 1
        self.in_bin += 1

    def _delivered(self) -> bool:
        """Every pencil in the bin counted and posted, and the server has answered for each."""
        assert self.bridge is not None
        # In this order: the bridge spools an event before it adds it to its count.
        return self.uncounted <= 0 and self.bridge.delivered()

    def await_delivery(self) -> None:
        """Wait until the server's answers account for every pencil in the bin."""
        s = self.settings
        bridge = self.bridge
        assert bridge is not None
        counted = self.wait(lambda: self.uncounted <= 0, self.count_timeout)
        if not self.wait(self._delivered, s.delivery_timeout if counted else 0.5):
            health = bridge.health()
            if len(bridge.spool):
                raise ClosedLoopError(
                    f"the bridge could not deliver {len(bridge.spool)} event(s) in "
                    f"{s.delivery_timeout:g} s: {health['problems'] or health['server']}"
                )
            log.warning(
                "%d pencils went into the bin; the bridge counted %d",
                self.pencils,
                bridge.exercises_counted,
            )

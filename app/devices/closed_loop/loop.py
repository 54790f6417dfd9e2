"""The closed loop: a simulated patient drops pencils on a simulated Scout Pro read by the bridge.

patient → scale → serial (a real pty) → bridge → API → engine → robot command → patient. The
patient (app/simulation/patient.py, passed in: devices do not import the simulation) reads the
robot's behaviour from ``robot-command`` and drops pencils at the times of a Poisson process
with the model's rate; the simulated balance (app/devices/scale_simulator.py) weighs the bin;
the scale bridge (app/devices/bridge.py) reads it over the pty, counts the settled increases
and posts them with its spool, exactly as it would read a real balance in a clinic.

Simulated time. The session's clock is the client's (a simulated-clock session), so the
patient and the bridge share one clock, ``SessionClock``: session time = the window's start
+ (monotonic - t0) * K at ``--speed`` K, stepped by the patient itself at speed 0 ("as fast as
it goes"). The bridge stamps its events with it. The balance's settling time (1.5 s) and the
bridge's poll and hold times (0.5 s each) are divided by K, so that pencils still settle one
by one or in small groups. Two things keep every pencil in the window it was dropped in:

- the clock waits a millisecond before each window's end until the bridge has delivered every
  pencil in the bin (it has counted them all and its spool is empty: the server has answered
  for each): the pan's settling and the post take no session time at a window's end;
- only then does the patient move the session's clock (``POST /clock``) to the window's end;
  the answer's ``exercise_total`` must be the number of pencils dropped (a warning if not).

Otherwise a pencil dropped just before the end would be stamped after it (and count in the
next window) or arrive after the clock had moved past it (and be refused as before the clock).

The bridge counts round(Δ / pencil) per settled increase and refuses more than ``max_pencils``
at once (not a patient's exercise): the patient never lets more pencils than that wait
uncounted in the bin, as a time-compressed pan could otherwise collect. At speed 0 the clock
jumps from one pencil to the next; a pencil that comes longer after the previous one than the
pan needs to settle and the bridge to count (2 s of session time) waits until the bridge has
counted the bin, so pencils group as a real balance would group them.
"""

from __future__ import annotations

import contextlib
import logging
import math
import shutil
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, Protocol

import httpx
import numpy as np

from app.adaptation.protocols import get_protocol
from app.adaptation.space import Behaviour, Space
from app.devices.bridge import BridgeSettings, ScaleBridge
from app.devices.event_spool import EventSpool
from app.devices.exercise_counter import CounterSettings, ExerciseCounter
from app.devices.exercise_poster import ExercisePoster
from app.devices.scale_simulator import ScaleSimulator, SimulatorSettings, pty_simulator
from app.devices.scout_pro import SerialSettings
from app.devices.serial_port import open_port

log = logging.getLogger("attune.simulate")

SETTLE_SECONDS = 1.5
"""A real balance's settling time after a pencil falls in, in session seconds."""
STEPPED_SPEED = 1000.0
"""At speed 0 the pan and the bridge run this many times faster than real time."""
EDGE_SECONDS = 0.001
"""The clock waits this much before a window's end: an event at the end is the next window's."""
MIN_WALL_SECONDS = 0.001
CAPACITY_GRAMS = 6200.0
"""The simulated balance's capacity (a Scout Pro SPX6201): 800 pencils of 7.5 g."""
BIN_FULL = 0.9
"""The bin is emptied when the next pencil would take it past this share of the capacity."""
ENDED = ("finished", "aborted")


class ClosedLoopError(Exception):
    """The closed loop cannot run or go on; the message says why."""


class _SessionEnded(Exception):
    """The clinic ended the session while the patient played it."""


class Patient(Protocol):
    """What the loop needs of a simulated patient (app/simulation/patient.py SimulatedPatient)."""

    @property
    def pencil_grams(self) -> float: ...

    def exercise_times(
        self,
        space: Space,
        behaviour: Behaviour,
        start: float,
        end: float,
        changed_at: float,
        rng: np.random.Generator,
    ) -> list[float]: ...


class SessionClock:
    """Session time shared by the simulated patient and the bridge, mapped to the session's clock.

    Running (speed K > 0): seconds = base + (monotonic - t0) * K, never past ``limit``, which
    the patient sets just before the window's end. Stepped (speed 0): it moves only when the
    patient moves it. ``now()`` is the session's clock time: ``origin`` + session seconds.
    """

    def __init__(
        self,
        origin: datetime,
        seconds: float,
        speed: float,
        *,
        monotonic: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if speed < 0 or not math.isfinite(speed):
            raise ValueError(f"speed {speed} must be 0 (stepped) or positive")
        self.origin = origin
        self.speed = speed
        self._monotonic = monotonic
        self._sleep = sleep
        self._lock = threading.Lock()
        self._base = seconds
        self._t0 = monotonic()
        self._limit = math.inf
        self._held = False

    @property
    def stepped(self) -> bool:
        return self.speed == 0

    def _seconds(self) -> float:
        if self.stepped or self._held:
            return self._base
        return min(self._base + (self._monotonic() - self._t0) * self.speed, self._limit)

    def seconds(self) -> float:
        """Session seconds now."""
        with self._lock:
            return self._seconds()

    def at(self, seconds: float) -> datetime:
        """The session's clock time at ``seconds`` of session time."""
        return self.origin + timedelta(seconds=seconds)

    def now(self) -> datetime:
        """The session's clock time now: what the bridge stamps its events with."""
        return self.at(self.seconds())

    def run(self, start: float, until: float) -> None:
        """Go on from ``start`` (a window's start) and wait at ``until`` (just before its end)."""
        with self._lock:
            self._base, self._t0, self._limit = start, self._monotonic(), until

    def hold(self) -> None:
        """Stop session time where it is (the session is paused)."""
        with self._lock:
            self._base, self._held = self._seconds(), True

    def release(self) -> None:
        """Let session time run again from where it was held."""
        with self._lock:
            self._t0, self._held = self._monotonic(), False

    def advance(self, seconds: float, *, budget: float = math.inf) -> bool:
        """Let session time reach ``seconds`` (at most the limit); False if ``budget`` wall
        seconds passed first. Running, it sleeps; stepped, it jumps."""
        with self._lock:
            target = min(seconds, self._limit)
            if self.stepped:
                self._base = max(self._base, target)
                return True
        deadline = self._monotonic() + budget
        while True:
            now = self.seconds()
            if now >= target:
                return True
            left = deadline - self._monotonic()
            if left <= 0:
                return False
            self._sleep(max(min((target - now) / self.speed, left, 0.05), 0.0002))


@dataclass(frozen=True)
class LoopSettings:
    """How the closed loop runs; the balance's and bridge's times are in session seconds."""

    speed: float = 60.0
    max_pencils: int = CounterSettings.max_pencils_per_step
    settle_seconds: float = SETTLE_SECONDS
    hold_seconds: float = CounterSettings.hold_seconds
    poll_seconds: float = BridgeSettings.poll_seconds
    stable_readings: int = CounterSettings.stable_readings
    noise_sd: float = 0.02
    noise_seed: int | None = None
    look_every: float = 0.2
    """Wall seconds between the patient's looks at the robot within a window (running only)."""
    delivery_timeout: float = 30.0
    """Wall seconds to wait at a window's end for the bridge to deliver the bin's pencils."""

    def __post_init__(self) -> None:
        if self.speed < 0 or not math.isfinite(self.speed):
            raise ValueError(f"speed {self.speed} must be 0 (as fast as it goes) or positive")
        if not 1 <= self.max_pencils <= 50:
            raise ValueError("max_pencils is 1-50 (the server's limit for one event)")

    @property
    def physics_speed(self) -> float:
        """How many times faster than real time the pan and the bridge run."""
        return self.speed or STEPPED_SPEED

    def wall(self, session_seconds: float) -> float:
        return max(session_seconds / self.physics_speed, MIN_WALL_SECONDS)

    @property
    def counting_seconds(self) -> float:
        """Session time the pan takes to settle and the bridge to count what fell in."""
        return self.settle_seconds + self.hold_seconds


@dataclass
class WindowRecord:
    """One window as the patient played it."""

    index: int
    start: float
    end: float
    behaviour: list[dict[str, Any]]
    version: int
    pencils: int
    exercise_total: int


@dataclass
class LoopResult:
    """What the closed loop did: pencils in the bin and what the server counted."""

    session_id: int
    status: str
    pencils: int
    exercise_total: int
    base_total: int
    windows: list[WindowRecord] = field(default_factory=list)
    versions: list[int] = field(default_factory=list)
    wall_seconds: float = 0.0
    consistent: bool | None = None
    serial_port: str = ""
    bridge_id: str = ""

    @property
    def counted(self) -> int:
        """Exercises the server counted during this run."""
        return self.exercise_total - self.base_total

    @property
    def ok(self) -> bool:
        return self.counted == self.pencils


def _detail(response: httpx.Response) -> str:
    try:
        body = response.json()
    except ValueError:
        return response.text.strip()[:200] or response.reason_phrase
    return str(body.get("detail", body)) if isinstance(body, dict) else str(body)[:200]


def _parse_time(text: str) -> datetime:
    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def describe_behaviour(parameters: list[dict[str, Any]]) -> str:
    """A behaviour in words, e.g. 'Supportive, 1.2 m, 0.1 m/s'."""
    return ", ".join(str(p["label"]) for p in parameters)


class ClosedLoop:
    """Plays one simulated-clock session through the whole path; ``run()`` returns the result.

    ``client`` is an httpx client on the server signed in as the session's clinician (for
    the session, its start and its clock); the scale and robot tokens are the session's.
    """

    def __init__(
        self,
        *,
        client: httpx.Client,
        session_id: int,
        scale_token: str,
        patient: Patient,
        rng: np.random.Generator,
        robot_token: str | None = None,
        settings: LoopSettings | None = None,
        start: datetime | None = None,
        on_window: Callable[[WindowRecord], None] | None = None,
        on_ready: Callable[[ClosedLoop], None] | None = None,
    ) -> None:
        self.client = client
        self.session_id = session_id
        self.scale_token = scale_token
        self.robot_token = robot_token
        self.patient = patient
        self.rng = rng
        self.settings = settings or LoopSettings()
        self.start = start
        self.on_window = on_window
        self.on_ready = on_ready
        self.pencils = 0
        self.in_bin = 0
        self.simulator: ScaleSimulator | None = None
        self.bridge: ScaleBridge | None = None
        self.serial_port = ""
        self.clock: SessionClock | None = None
        self._bridge_thread: threading.Thread | None = None
        self._bridge_stop = threading.Event()
        self._bridge_exit: int | None = None
        self._spool_dir: Path | None = None
        self._robot = httpx.Client(
            base_url=str(client.base_url),
            headers={"Authorization": f"Bearer {robot_token}"} if robot_token else None,
            timeout=client.timeout,
        )

    # The server --------------------------------------------------------------------------

    @property
    def _url(self) -> str:
        return f"/api/sessions/{self.session_id}"

    def _session(self) -> dict[str, Any]:
        try:
            response = self.client.get(self._url)
        except httpx.TransportError as exc:
            raise ClosedLoopError(f"cannot reach the server: {exc}") from None
        if response.status_code != 200:
            raise ClosedLoopError(
                f"cannot read session {self.session_id} (HTTP {response.status_code}): "
                f"{_detail(response)}"
            )
        return response.json()

    def _post(self, path: str, body: dict[str, Any]) -> httpx.Response:
        try:
            return self.client.post(f"{self._url}{path}", json=body)
        except httpx.TransportError as exc:
            raise ClosedLoopError(f"cannot reach the server: {exc}") from None

    def command(self) -> dict[str, Any] | None:
        """The robot command, as the robot reads it; None once the session has ended."""
        client = self._robot if self.robot_token else self.client
        try:
            response = client.get(f"{self._url}/robot-command")
        except httpx.TransportError as exc:
            raise ClosedLoopError(f"cannot reach the server: {exc}") from None
        # The robot token expires when the session ends.
        if response.status_code == 401 and self.robot_token and self._session()["status"] in ENDED:
            return None
        if response.status_code != 200:
            raise ClosedLoopError(
                f"cannot read the robot command (HTTP {response.status_code}): {_detail(response)}"
            )
        return response.json()

    def _check_tokens(self) -> None:
        """Fail before anything starts when a device token is not this session's."""
        if self.robot_token:
            response = self._robot.get(f"{self._url}/robot-command")
            if response.status_code in (401, 403):
                raise ClosedLoopError(f"the robot token is refused: {_detail(response)}")
        # A first health report, as the bridge sends: the one call a scale token may make
        # that counts nothing.
        try:
            probe = self.client.post(
                f"{self._url}/scale-health",
                headers={"Authorization": f"Bearer {self.scale_token}"},
                json={"status": "ok", "problems": [], "spool": 0},
            )
        except httpx.TransportError as exc:
            raise ClosedLoopError(f"cannot reach the server: {exc}") from None
        if probe.status_code != 204:
            raise ClosedLoopError(
                f"the scale token is refused (HTTP {probe.status_code}): {_detail(probe)}"
            )

    # The balance and the bridge ----------------------------------------------------------

    def _start_devices(self, clock: SessionClock) -> None:
        s = self.settings
        simulator, path = pty_simulator(
            SimulatorSettings(
                pencil_grams=self.patient.pencil_grams,
                noise_sd=s.noise_sd,
                settle_seconds=s.wall(s.settle_seconds),
                capacity_grams=CAPACITY_GRAMS,
                seed=s.noise_seed,
            )
        )
        self.simulator, self.serial_port = simulator.start(), path
        self._spool_dir = Path(tempfile.mkdtemp(prefix="attune-closed-loop-"))
        spool = EventSpool(
            self._spool_dir / f"scale-spool-session-{self.session_id}.jsonl",
            session_id=self.session_id,
        )
        poll = s.wall(s.poll_seconds)
        poster = ExercisePoster(str(self.client.base_url), self.session_id, self.scale_token)
        # The bridge knows the pencil weight, as after `attune scale bridge --calibrate N`.
        counter = ExerciseCounter(
            CounterSettings(
                pencil_grams=self.patient.pencil_grams,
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
            self._bridge_exit = bridge.run(self._bridge_stop)

        self._bridge_thread = threading.Thread(target=run, name="closed-loop-bridge", daemon=True)
        self._bridge_thread.start()
        # The first settled weight is the baseline: the empty bin, before any pencil.
        deadline = time.monotonic() + 10
        while bridge.counter.baseline is None:
            if not self._bridge_thread.is_alive():
                raise ClosedLoopError(f"the scale bridge stopped (exit {self._bridge_exit})")
            if time.monotonic() > deadline:
                raise ClosedLoopError("the scale bridge did not settle on the empty bin in 10 s")
            time.sleep(0.002)

    def _stop_devices(self) -> None:
        bridge = self.bridge
        if bridge is not None:
            # The session is over (its scale token expired): no last health report to send.
            bridge.on_health = None
            self._bridge_stop.set()
            if self._bridge_thread is not None:
                self._bridge_thread.join(timeout=30)
            bridge.close()
        if self.simulator is not None:
            self.simulator.close()
        if self._spool_dir is not None:
            shutil.rmtree(self._spool_dir, ignore_errors=True)
        self._robot.close()

    def _uncounted(self) -> int:
        assert self.bridge is not None
        return self.pencils - self.bridge.exercises_counted

    def _wait(self, done: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not done():
            if self.bridge is not None and self.bridge.fatal is not None:
                fatal = self.bridge.fatal
                if fatal.status == 401 and self._session()["status"] in ENDED:
                    raise _SessionEnded  # its scale token expired with it
                raise ClosedLoopError(
                    f"the server refused the scale bridge (HTTP {fatal.status}: {fatal.reason})"
                )
            if time.monotonic() > deadline:
                return False
            time.sleep(0.001)
        return True

    @property
    def _count_timeout(self) -> float:
        """Wall seconds the pan and the bridge may take to count what is in the bin."""
        s = self.settings
        return 2.0 + 10 * s.wall(s.counting_seconds + s.poll_seconds * s.stable_readings)

    def _empty_bin(self) -> None:
        """Take every pencil out, as a therapist empties a full bin: the bridge re-baselines."""
        assert self.simulator is not None and self.bridge is not None
        if not self._wait(lambda: self._uncounted() <= 0, self._count_timeout):
            log.warning("the bridge has not counted the bin's %d pencils", self.pencils)
        self.simulator.remove(self.in_bin)
        log.info("the bin is full: %d pencils taken out", self.in_bin)
        self.in_bin = 0
        half = self.patient.pencil_grams / 2
        counter = self.bridge.counter
        if not self._wait(
            lambda: counter.baseline is not None and abs(counter.baseline) < half,
            self._count_timeout,
        ):
            log.warning("the bridge has not seen the bin emptied")

    def _drop(self, at: float, previous: float) -> None:
        """One pencil into the bin; never more than max_pencils waiting to be counted."""
        s = self.settings
        assert self.simulator is not None and self.clock is not None
        if (self.in_bin + 1) * self.patient.pencil_grams > BIN_FULL * CAPACITY_GRAMS:
            self._empty_bin()
        # Stepped, time enough has passed for the pan to settle and the bridge to count.
        stepped_on = self.clock.stepped and at - previous >= s.counting_seconds
        if stepped_on and not self._wait(lambda: self._uncounted() <= 0, self._count_timeout):
            log.warning("the bridge has not counted the bin's %d pencils", self.pencils)
        if self._uncounted() >= s.max_pencils and not self._wait(
            lambda: self._uncounted() < s.max_pencils, self._count_timeout
        ):
            log.warning(
                "%d pencils uncounted: the bridge counts no more than %d at once",
                self._uncounted(),
                s.max_pencils,
            )
        self.simulator.drop()
        self.pencils += 1
        self.in_bin += 1

    def _delivered(self) -> bool:
        """Every pencil in the bin counted and posted, and the server has answered for each."""
        bridge = self.bridge
        assert bridge is not None
        # In this order: the bridge spools an event before it adds it to its count.
        return self._uncounted() <= 0 and len(bridge.spool) == 0

    def _await_delivery(self) -> None:
        """Wait until the server's answers account for every pencil in the bin."""
        s = self.settings
        assert self.bridge is not None
        bridge = self.bridge
        counted = self._wait(lambda: self._uncounted() <= 0, self._count_timeout)
        if not self._wait(self._delivered, s.delivery_timeout if counted else 0.5):
            health = bridge.health()
            if len(bridge.spool):
                raise ClosedLoopError(
                    f"the bridge could not deliver {len(self.bridge.spool)} event(s) in "
                    f"{s.delivery_timeout:g} s: {health['problems'] or health['server']}"
                )
            log.warning(
                "%d pencils went into the bin; the bridge counted %d",
                self.pencils,
                bridge.exercises_counted,
            )

    # The session -------------------------------------------------------------------------

    def _begin(self, session: dict[str, Any]) -> tuple[datetime, float]:
        """Start the session if it has not started; (origin, session seconds now)."""
        if session["status"] == "created":
            start = self.start or datetime.now(UTC).replace(microsecond=0)
            response = self._post("/start", {"at": start.isoformat()})
            if response.status_code != 200:
                raise ClosedLoopError(f"cannot start the session: {_detail(response)}")
            return start, 0.0
        # Session time so far, and the clock time it was reached at (pauses left out).
        active = float(session["active_seconds"])
        return _parse_time(session["clock_time"]) - timedelta(seconds=active), active

    def _follow_pause(self, command: dict[str, Any]) -> dict[str, Any] | None:
        """While a clinician has paused the session, hold still; the command once it runs."""
        assert self.clock is not None
        if command["status"] != "paused":
            return command
        log.info("the session is paused: the patient waits")
        self.clock.hold()
        while command is not None and command["status"] == "paused":
            time.sleep(0.1)
            command = self.command()
        if command is not None and command["status"] == "running":
            session = self._session()
            # A resume at a later clock time shifts session time against the clock.
            active = float(session["active_seconds"])
            self.clock.origin = _parse_time(session["clock_time"]) - timedelta(seconds=active)
            self.clock.release()
            log.info("the session runs again")
        return command

    def run(self) -> LoopResult:
        """Play the session to its end (or until a clinician ends it); the result."""
        began = time.monotonic()
        session = self._session()
        if session["clock"] != "simulated":
            raise ClosedLoopError(
                f"session {self.session_id} follows the live clock: the closed loop needs a "
                "simulated-clock session (for a live one, run attune scale simulate and "
                "attune scale bridge)"
            )
        if session["status"] in ENDED:
            raise ClosedLoopError(f"session {self.session_id} is {session['status']} already")
        if session["status"] == "paused":
            raise ClosedLoopError(f"session {self.session_id} is paused: resume it first")
        self._check_tokens()
        space = get_protocol(session["protocol"]).space(session["personality"])
        window = float(session["settings"]["window_seconds"])
        length = float(session["session_seconds"])
        base_total = int(session["exercise_total"])
        result = LoopResult(self.session_id, session["status"], 0, base_total, base_total)
        # The devices get a clock before the session has one: set when it starts.
        self.clock = clock = SessionClock(datetime.now(UTC), 0.0, self.settings.speed)
        try:
            self._start_devices(clock)
            assert self.bridge is not None
            result.serial_port, result.bridge_id = self.serial_port, self.bridge.spool.bridge_id
            origin, t = self._begin(session)
            clock.origin = origin
            if self.on_ready is not None:
                self.on_ready(self)
            with contextlib.suppress(_SessionEnded):
                self._play(space, window, length, t, base_total, result)
        finally:
            self._stop_devices()
        final = self._session()
        result.status, result.exercise_total = final["status"], final["exercise_total"]
        result.pencils = self.pencils
        verdict = self.client.get(f"{self._url}/verify")
        if verdict.status_code == 200:
            result.consistent = verdict.json()["consistent"]
        result.wall_seconds = time.monotonic() - began
        return result

    def _play(
        self,
        space: Space,
        window: float,
        length: float,
        t: float,
        base_total: int,
        result: LoopResult,
    ) -> None:
        clock = self.clock
        assert clock is not None
        version: int | None = None
        changed_at = -math.inf
        while t < length - 1e-9:
            index = int(t / window + 1e-9)
            start, end = t, min((index + 1) * window, length)
            clock.run(start, end - EDGE_SECONDS)
            command = self.command()
            command = command and self._follow_pause(command)
            if command is None or command["status"] in ENDED:
                break
            if version is not None and command["version"] != version:
                changed_at = start  # the behaviour changed as the last window closed
            version = command["version"]
            if not result.versions or result.versions[-1] != version:
                result.versions.append(version)
            parameters = command["parameters"]
            behaviour = tuple(p["level"] for p in parameters)
            times = self.patient.exercise_times(space, behaviour, start, end, changed_at, self.rng)
            dropped_before, previous, i = self.pencils, -math.inf, 0
            look_at = time.monotonic() + self.settings.look_every
            while True:
                # The next pencil's time, then the window's end (the clock waits just before it).
                target = times[i] if i < len(times) else end
                if not clock.advance(target, budget=max(look_at - time.monotonic(), 0.0)):
                    # The patient looks at the robot: a clinician may have changed it.
                    look_at = time.monotonic() + self.settings.look_every
                    command = self.command()
                    command = command and self._follow_pause(command)
                    if command is None or command["status"] in ENDED:
                        return
                    if command["version"] != version:
                        version, parameters = command["version"], command["parameters"]
                        result.versions.append(version)
                        behaviour = tuple(p["level"] for p in parameters)
                        changed_at = now = clock.seconds()
                        times = times[:i] + self.patient.exercise_times(
                            space, behaviour, now, end, changed_at, self.rng
                        )
                    continue
                if i == len(times):
                    break
                self._drop(times[i], previous)
                previous = times[i]
                i += 1
            expected = base_total + self.pencils
            self._await_delivery()
            response = self._post("/clock", {"now": clock.at(end).isoformat()})
            if response.status_code == 409:
                status = self._session()["status"]
                if status in ENDED:
                    log.info("the session was %s by the clinic", status)
                    return
            if response.status_code != 200:
                raise ClosedLoopError(
                    f"cannot move the session's clock (HTTP {response.status_code}): "
                    f"{_detail(response)}"
                )
            session = response.json()
            if session["exercise_total"] != expected:
                log.warning(
                    "window %d: the bin holds %d pencils but the server counts %d",
                    index + 1,
                    self.pencils,
                    session["exercise_total"] - base_total,
                )
            record = WindowRecord(
                index=index,
                start=start,
                end=end,
                behaviour=parameters,
                version=version,
                pencils=self.pencils - dropped_before,
                exercise_total=session["exercise_total"],
            )
            result.windows.append(record)
            if self.on_window is not None:
                self.on_window(record)
            if session["status"] in ENDED:
                return
            t = end


def sign_in(server: str, username: str, password: str, *, timeout: float = 10.0) -> httpx.Client:
    """An httpx client on ``server`` signed in as the clinician; ClosedLoopError if not."""
    client = httpx.Client(base_url=server.rstrip("/"), timeout=timeout)
    try:
        response = client.post("/api/auth/token", data={"username": username, "password": password})
    except httpx.TransportError as exc:
        client.close()
        raise ClosedLoopError(f"cannot reach the server at {server}: {exc}") from None
    if response.status_code != 200:
        client.close()
        raise ClosedLoopError(f"cannot sign in as {username!r}: {_detail(response)}")
    client.headers["Authorization"] = f"Bearer {response.json()['access_token']}"
    return client


def format_window(record: WindowRecord) -> str:
    """One line per window for the command line."""

    def mmss(seconds: float) -> str:
        return f"{int(seconds) // 60}:{int(seconds) % 60:02d}"

    return (
        f"  window {record.index + 1:>2}  {mmss(record.start):>5}-{mmss(record.end):<5}  "
        f"{describe_behaviour(record.behaviour):<40} {record.pencils:>3} pencils "
        f"(server total {record.exercise_total})"
    )

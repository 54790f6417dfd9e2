"""The closed loop: a simulated patient drops pencils on a simulated Scout Pro read by the bridge.

patient → scale → serial (a real pty) → bridge → API → engine → robot command → patient. The
patient (app/simulation/patient.py, passed in: devices do not import the simulation) reads the
robot's behaviour from ``robot-command`` and drops pencils at the times of a Poisson process
with the model's rate; the simulated balance weighs the bin and the scale bridge reads it over
the pty, counts the settled increases and posts them with its spool, exactly as it would read
a real balance in a clinic (app/devices/closed_loop/scale_rig.py). The session's calls go
through app/devices/closed_loop/session_client.py.

Simulated time. The session's clock is the client's (a simulated-clock session), so the
patient and the bridge share one clock, ``SessionClock`` (clock.py): session time = the
window's start + (monotonic - t0) * K at ``--speed`` K, stepped by the patient itself at speed
0 ("as fast as it goes"). The bridge stamps its events with it. Two things keep every pencil
in the window it was dropped in:

- the clock waits a millisecond before each window's end until the bridge has delivered every
  pencil in the bin (it has counted them all and its spool is empty: the server has answered
  for each): the pan's settling and the post take no session time at a window's end;
- only then does the patient move the session's clock (``POST /clock``) to the window's end;
  the answer's ``exercise_total`` must be the number of pencils dropped (a warning if not).

Otherwise a pencil dropped just before the end would be stamped after it (and count in the
next window) or arrive after the clock had moved past it (and be refused as before the clock).

The clinic's controls. The patient looks at the robot command every ``look_every`` wall
seconds: a new behaviour (a clinician's override) changes the pencils still
to come; a pause holds session time and the patient rests until the session runs again (the
bridge holds what it counted meanwhile, so nothing is refused); a stop or an abort ends the
play.

At speed 0 the clock jumps from one pencil to the next; a pencil that comes longer after the
previous one than the pan needs to settle and the bridge to count (2 s of session time) waits
until the bridge has counted the bin, so pencils group as a real balance would group them.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any, Protocol

import httpx
import numpy as np

from app.adaptation.protocols import get_protocol
from app.adaptation.space import Behaviour, Space
from app.devices.closed_loop.clock import SessionClock
from app.devices.closed_loop.scale_rig import ScaleRig, SessionEnded
from app.devices.closed_loop.session_client import SessionClient, session_origin
from app.devices.closed_loop.settings import ClosedLoopError, LoopSettings
from app.devices.common.http import detail
from app.devices.scale.bridge import ScaleBridge

log = logging.getLogger("attune.simulate")

EDGE_SECONDS = 0.001
"""The clock waits this much before a window's end: an event at the end is the next window's."""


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
    cut_short: bool = False
    """The clinic stopped or aborted the session before its length."""

    @property
    def counted(self) -> int:
        """Exercises the server counted during this run."""
        return self.exercise_total - self.base_total

    @property
    def ok(self) -> bool:
        return self.counted == self.pencils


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
        self.session_id = session_id
        self.scale_token = scale_token
        self.patient = patient
        self.rng = rng
        self.settings = settings or LoopSettings()
        self.start = start
        self.on_window = on_window
        self.on_ready = on_ready
        self.session = SessionClient(client, session_id, robot_token)
        self.scale = ScaleRig(
            server=str(client.base_url),
            session_id=session_id,
            scale_token=scale_token,
            pencil_grams=patient.pencil_grams,
            settings=self.settings,
            status=self.session.status,
        )
        self.clock: SessionClock | None = None

    @property
    def pencils(self) -> int:
        """Pencils the patient has dropped into the bin."""
        return self.scale.pencils

    @property
    def serial_port(self) -> str:
        """The pty the simulated balance talks on."""
        return self.scale.serial_port

    @property
    def bridge(self) -> ScaleBridge | None:
        """The scale bridge, once the devices have started."""
        return self.scale.bridge

    # The session -------------------------------------------------------------------------

    def _look(self) -> dict[str, Any] | None:
        """The robot command once the session runs; None once it has ended.

        While a clinician has paused the session, session time holds and the patient rests.
        """
        assert self.clock is not None
        command = self.session.command()
        if command is not None and command["status"] == "paused":
            log.info("the session is paused: the patient rests")
            self.clock.hold()
            while command is not None and command["status"] == "paused":
                time.sleep(0.1)
                command = self.session.command()
            if command is not None and command["status"] == "running":
                self.clock.origin = session_origin(self.session.session())
                self.clock.release()
                log.info("the session runs again")
        if command is None or command["ended"]:
            return None
        return command

    def run(self) -> LoopResult:
        """Play the session to its end (or until a clinician ends it); the result."""
        began = time.monotonic()
        session = self.session.session()
        if session["clock"] != "simulated":
            raise ClosedLoopError(
                f"session {self.session_id} follows the live clock: the closed loop needs a "
                "simulated-clock session (for a live one, run attune scale simulate and "
                "attune scale bridge)"
            )
        if session["ended"]:
            raise ClosedLoopError(f"session {self.session_id} is {session['status']} already")
        if session["status"] == "paused":
            raise ClosedLoopError(f"session {self.session_id} is paused: resume it first")
        self.session.check_tokens(self.scale_token)
        space = get_protocol(session["protocol"]).space(session["personality"])
        window = float(session["settings"]["window_seconds"])
        length = float(session["session_seconds"])
        base_total = int(session["exercise_total"])
        result = LoopResult(self.session_id, session["status"], 0, base_total, base_total)
        # The devices get a clock before the session has one: set when it starts.
        self.clock = clock = SessionClock(datetime.now(UTC), 0.0, self.settings.speed)
        try:
            self.scale.start(clock)
            assert self.scale.bridge is not None
            result.serial_port = self.scale.serial_port
            result.bridge_id = self.scale.bridge.spool.bridge_id
            origin, t = self.session.begin(session, self.start)
            clock.origin = origin
            if self.on_ready is not None:
                self.on_ready(self)
            with contextlib.suppress(SessionEnded):
                self._play(space, window, length, t, base_total, result)
        finally:
            self.scale.stop()
            self.session.close()
        final = self.session.session()
        result.status, result.exercise_total = final["status"], final["exercise_total"]
        result.pencils = self.pencils
        played = result.windows[-1].end if result.windows else t
        result.cut_short = final["status"] == "aborted" or played < length - 1e-9
        result.consistent = self.session.consistent()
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
            command = self._look()
            if command is None:
                return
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
                reached = clock.advance(target, budget=max(look_at - time.monotonic(), 0.0))
                if not reached or (i < len(times) and time.monotonic() >= look_at):
                    # The patient looks at the robot: a clinician may have changed, paused or
                    # ended the session.
                    look_at = time.monotonic() + self.settings.look_every
                    command = self._look()
                    if command is None:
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
                    if not reached:
                        continue
                if i == len(times):
                    break
                self.scale.drop(
                    counted_first=clock.stepped
                    and times[i] - previous >= self.settings.counting_seconds
                )
                previous = times[i]
                i += 1
            expected = base_total + self.pencils
            self.scale.await_delivery()
            if self._look() is None:  # a pause at the window's end passes before the clock moves
                return
            response = self.session.post("/clock", {"now": clock.at(end).isoformat()})
            if response.status_code == 409:
                session = self.session.session()
                if session["ended"]:
                    log.info("the session was %s by the clinic", session["status"])
                    return
            if response.status_code != 200:
                raise ClosedLoopError(
                    f"cannot move the session's clock (HTTP {response.status_code}): "
                    f"{detail(response)}"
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
            if session["ended"]:
                return
            t = end

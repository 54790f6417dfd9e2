"""The closed loop of Mitsunaga 2008: a simulated participant seen by motion capture.

participant → 60 Hz frames → motion-capture bridge (its spool and poster) → API → pose
scoring → PGRL → robot command → participant. The participant (app/simulation/
proxemics_participant.py ``Performer``, passed in as ``perform``: devices do not import the
simulation) reads the behaviour and its parameters from ``robot-command`` at each behaviour's
start and moves for it; the bridge posts the frames exactly as it posts a capture system's.

Simulated time: the session's clock is the client's. Each behaviour's frames are stamped in
session time (the session's start + session seconds) and handed to the bridge as the time
passes at ``speed`` (0: at once); when the bridge has delivered them all, the loop moves the
session's clock to the behaviour's end (``POST /clock``), which closes and scores it.
"""

from __future__ import annotations

import logging
import math
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import httpx

from app.adaptation.pose import Sample
from app.adaptation.protocols import get_protocol
from app.devices.closed_loop.session_client import SessionClient
from app.devices.closed_loop.settings import ClosedLoopError
from app.devices.common.http import detail
from app.devices.common.server_clock import ServerClock
from app.devices.mocap.bridge import BridgeSettings, MocapBridge
from app.devices.mocap.frames import Frame
from app.devices.mocap.poster import PosePoster
from app.devices.mocap.sources import QueueSource
from app.devices.mocap.spool import MocapSpool

log = logging.getLogger("attune.simulate")

Perform = Callable[[dict[str, float], str, float, float], list[Sample]]
"""(behaviour, interaction key, start epoch seconds, seconds) -> the behaviour's frames."""


@dataclass
class BehaviourRecord:
    """One behaviour as the participant performed it and the server scored it."""

    index: int
    start: float
    end: float
    interaction: str
    behaviour: dict[str, float]
    frames: int
    reward: float | None
    movement_mm: float | None
    gaze_fraction: float | None


@dataclass
class ProxemicsResult:
    """What the loop did: frames sent, what the server took, the behaviours it scored."""

    session_id: int
    status: str
    frames: int = 0
    accepted: int = 0
    refused: int = 0
    behaviours: list[BehaviourRecord] = field(default_factory=list)
    consistent: bool | None = None
    wall_seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """Every frame sent was taken by the server."""
        return self.accepted == self.frames and self.refused == 0


def _frame(sample: Sample) -> tuple[datetime, Frame]:
    h, r = sample.human, sample.robot
    at = datetime.fromtimestamp(sample.t, UTC)
    return at, Frame(sample.t, (h.x, h.y, h.heading), (r.x, r.y, r.heading))


class ProxemicsLoop:
    """Plays a simulated-clock mitsunaga-proxemics session; ``run()`` returns the result."""

    def __init__(
        self,
        *,
        client: httpx.Client,
        session_id: int,
        mocap_token: str,
        perform: Perform,
        robot_token: str | None = None,
        speed: float = 60.0,
        start: datetime | None = None,
        spool: str | Path | None = None,
        on_behaviour: Callable[[BehaviourRecord], None] | None = None,
        delivery_timeout: float = 60.0,
    ) -> None:
        self.client = client
        self.session_id = session_id
        self.mocap_token = mocap_token
        self.perform = perform
        self.speed = speed
        self.start = start
        self.spool_path = spool
        self.on_behaviour = on_behaviour
        self.delivery_timeout = delivery_timeout
        self.session = SessionClient(client, session_id, robot_token)

    def _check(self, session: dict[str, Any]) -> None:
        if session["clock"] != "simulated":
            raise ClosedLoopError(
                f"session {self.session_id} follows the live clock: the simulated participant "
                "needs a simulated-clock session (for a live one, run attune mocap bridge)"
            )
        if get_protocol(session["protocol"]).reward != "pose":
            raise ClosedLoopError(
                f"session {self.session_id} runs {session['protocol']}, which is not scored by "
                "motion capture"
            )
        if session["ended"]:
            raise ClosedLoopError(f"session {self.session_id} is {session['status']} already")
        if session["status"] == "paused":
            raise ClosedLoopError(f"session {self.session_id} is paused: resume it first")

    def run(self) -> ProxemicsResult:
        """Play the session to its end (or until a clinician ends it)."""
        began = time.monotonic()
        session = self.session.session()
        self._check(session)
        window = float(session["settings"]["window_seconds"])
        length = float(session["session_seconds"])
        result = ProxemicsResult(self.session_id, session["status"])
        with tempfile.TemporaryDirectory(prefix="attune-mocap-") as folder:
            spool = Path(self.spool_path or Path(folder) / "spool.jsonl")
            source = QueueSource()
            poster = PosePoster(str(self.client.base_url), self.session_id, self.mocap_token)
            bridge = MocapBridge(
                source=source,
                poster=poster,
                spool=MocapSpool(spool, session_id=self.session_id),
                server_clock=ServerClock(),
                # A second of capture a batch; sent as soon as it is handed over.
                # The participant waits for the server between behaviours: never "silent".
                settings=BridgeSettings(
                    batch_seconds=1.0, flush_seconds=0.0, silent_seconds=math.inf
                ),
                on_health=poster.post_health,  # the live page shows the bridge's state
            )
            thread = threading.Thread(target=bridge.run, name="mocap-bridge", daemon=True)
            thread.start()
            try:
                origin, t = self.session.begin(session, self.start)
                self._play(bridge, source, origin, t, window, length, result)
            finally:
                source.end()
                thread.join(timeout=self.delivery_timeout)
                bridge.stop()
                health = bridge.health()
                bridge.close()
                self.session.close()
        result.accepted = health["server"]["samples_accepted"]
        result.refused = health["server"]["samples_rejected"]
        final = self.session.session()
        result.status = final["status"]
        result.consistent = self.session.consistent()
        result.wall_seconds = time.monotonic() - began
        return result

    def _deliver(self, bridge: MocapBridge, frames: int) -> None:
        """Wait until the bridge has read ``frames`` frames and the server has them all."""
        deadline = time.monotonic() + self.delivery_timeout
        while not bridge.delivered(frames):
            if bridge.fatal is not None:
                raise ClosedLoopError(f"the server refused the bridge: {bridge.fatal.reason}")
            if time.monotonic() > deadline:
                raise ClosedLoopError(
                    f"the bridge did not deliver the frames in {self.delivery_timeout:g} s"
                )
            time.sleep(0.002)

    def _play(
        self,
        bridge: MocapBridge,
        source: QueueSource,
        origin: datetime,
        t: float,
        window: float,
        length: float,
        result: ProxemicsResult,
    ) -> None:
        while t < length - 1e-9:
            command = self.session.command()
            while command is not None and command["status"] == "paused":
                time.sleep(0.1)  # a clinician paused it: the participant waits
                command = self.session.command()
                if command is not None and command["status"] == "running":
                    origin, t = self.session.begin(self.session.session(), self.start)
            if command is None or command["ended"]:
                return
            index = int(t / window + 1e-9)
            start, end = t, min((index + 1) * window, length)
            behaviour = {p["name"]: float(p["value"]) for p in command["parameters"]}
            key = command["interaction"]["key"]
            at = origin.timestamp()
            frames = self.perform(behaviour, key, at + start, end - start)
            frames = [f for f in frames if f.t < at + end]  # the next behaviour's are its own
            self._hand_over(source, frames)
            result.frames += len(frames)
            self._deliver(bridge, result.frames)
            response = self.session.post(
                "/clock", {"now": (origin + timedelta(seconds=end)).isoformat()}
            )
            if response.status_code == 409 and self.session.session()["ended"]:
                return  # a clinician ended it
            if response.status_code != 200:
                raise ClosedLoopError(
                    f"cannot move the session's clock (HTTP {response.status_code}): "
                    f"{detail(response)}"
                )
            read = response.json()
            closed = next((w for w in reversed(read["windows"]) if w["index"] == index), None)
            record = BehaviourRecord(
                index=index,
                start=start,
                end=end,
                interaction=key,
                behaviour=behaviour,
                frames=len(frames),
                reward=None if closed is None else closed["reward"],
                movement_mm=None if closed is None else closed.get("movement_mm"),
                gaze_fraction=None if closed is None else closed.get("gaze_fraction"),
            )
            result.behaviours.append(record)
            if self.on_behaviour is not None:
                self.on_behaviour(record)
            if read["ended"]:
                return
            t = end

    def _hand_over(self, source: QueueSource, frames: list[Sample]) -> None:
        """Give the bridge the frames as session time passes at ``speed`` (0: at once), a
        quarter of a wall second's worth at a time, each once its time has come."""
        if not self.speed or not frames:
            source.put([_frame(f) for f in frames])
            return
        began, first, span = time.monotonic(), frames[0].t, 0.25 * self.speed
        i = 0
        while i < len(frames):
            j = i
            while j < len(frames) and frames[j].t < frames[i].t + span:
                j += 1
            wait = (frames[j - 1].t - first) / self.speed - (time.monotonic() - began)
            if wait > 0:
                time.sleep(wait)
            source.put([_frame(f) for f in frames[i:j]])
            i = j


def format_behaviour(record: BehaviourRecord) -> str:
    """One line per behaviour for the command line."""

    def mmss(seconds: float) -> str:
        return f"{int(seconds) // 60}:{int(seconds) % 60:02d}"

    values = ", ".join(f"{v:.2f}" for v in record.behaviour.values())
    scored = (
        "not scored"
        if record.reward is None
        else f"moved {record.movement_mm or 0:.0f} mm, "
        f"gaze {100 * (record.gaze_fraction or 0):.0f}%, R {record.reward:.0f}"
    )
    return (
        f"  behaviour {record.index + 1:>3}  {mmss(record.start):>5}-{mmss(record.end):<5} "
        f"{record.interaction:<20} [{values}]  {scored}"
    )


def format_learned(
    timeline: dict[str, Any],
    preferred: dict[str, float],
    acceptable: dict[str, tuple[float, float]],
) -> str:
    """The server's learned values (mean of the last quarter, Table II) against a
    participant's preferred values and acceptable intervals."""
    learned = timeline.get("learned") or {}
    lines = ["Learned (mean of the last quarter) against the participant's preference:"]
    for p in timeline["parameters"]:
        if p["name"] not in learned:
            continue
        value = learned[p["name"]]
        low, high = acceptable[p["name"]]
        inside = "" if low <= value <= high else "  outside"
        title = f"{p['title']} ({p['unit']})" if p.get("unit") else p["title"]
        lines.append(
            f"  {title:<24} {value:>7.2f}  preferred {preferred[p['name']]:>5.2f}"
            f"  acceptable [{low:.2f}, {high:.2f}]{inside}"
        )
    return "\n".join(lines)

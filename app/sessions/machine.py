"""The session machine: lifecycle, clock and windows of one session, pure and replayable.

Every input (start, an exercise, a clock call, pause, an override, ...) returns the list
of log entries it causes, in order, the input's own entry among them. Nothing here reads
a clock or a database: the service stores the entries, and replaying the inputs of a log
through a fresh machine gives the same entries and the same state (app/sessions/entry_types.py
says which entries are inputs and how each is fed in).

Session time ("active seconds") runs only while the session runs: a pause stops it, and
windows are cut from it, so a pause neither closes nor shortens a window.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from app.adaptation.engine import Engine
from app.adaptation.errors import AdaptationError
from app.adaptation.gate import Gate
from app.adaptation.pose import LATE_SECONDS, BehaviourScore, Sample
from app.adaptation.protocols import get_protocol
from app.adaptation.rng import generator
from app.adaptation.space import Behaviour

STATUSES = ("created", "running", "paused", "finished", "aborted")
# A session in one of these has ended: it takes no more inputs and its device tokens expire.
ENDED = ("finished", "aborted")


class SessionStateError(AdaptationError):
    """An input the session cannot take in its present state (e.g. exercises while paused)."""

    status = 409


class TimeWentBackwards(SessionStateError):
    """An input stamped before the session's clock: a session's time only moves forward."""


@dataclass(frozen=True)
class Entry:
    """One log entry the machine produced; ``input`` marks the caller's own."""

    type: str
    at: datetime
    data: dict[str, Any]
    input: bool = False


def _seconds(at: datetime) -> float:
    return at.timestamp()


def _at(seconds: float) -> datetime:
    return datetime.fromtimestamp(seconds, UTC)


def _atomic(method: Callable) -> Callable:
    """An input that fails leaves the machine exactly as it was, with nothing to log."""

    @functools.wraps(method)
    def wrapper(self: SessionMachine, *args: Any, **kwargs: Any) -> Any:
        # The state last written (stored after the previous input) is the state as it is,
        # for nothing but an input changes the machine: no second to_json per input.
        saved = self._written if self._written is not None else self.to_json()
        self._written = None
        try:
            return method(self, *args, **kwargs)
        except Exception:
            # A deep copy: the restored machine may hold the lists it is built from, and
            # ``saved`` may be the stored state the session row holds.
            self.__dict__.update(SessionMachine.from_json(copy.deepcopy(saved)).__dict__)
            raise

    return wrapper


@dataclass
class SessionMachine:
    protocol: str
    personality: str
    window_seconds: float
    session_seconds: float
    engine: Engine
    status: str = "created"
    started: float | None = None
    paused_since: float | None = None
    paused_total: float = 0.0
    clock: float | None = None
    window_index: int = 0
    window_exercises: int = 0
    exercise_total: int = 0
    behaviour_version: int = 0
    control: str = "learner"  # or "override", "frozen"
    # Mitsunaga 2008: windows are scored from motion capture, not from exercises.
    scored_by_pose: bool = False
    window_pose: dict[str, Any] = field(default_factory=lambda: BehaviourScore().to_json())
    last_pose: list[float] | None = None  # the last 5 Hz point, [t, hx, hy, hh, rx, ry, rh]
    seed: int | None = None  # the session's: a protocol's schedule of behaviours follows it
    entries: list[Entry] = field(default_factory=list, repr=False)
    # What to_json last gave, until the next input: what an input that fails goes back to.
    _written: dict[str, Any] | None = field(default=None, init=False, repr=False, compare=False)

    # --- building --------------------------------------------------------------------

    @classmethod
    def create(
        cls,
        *,
        protocol: str,
        personality: str,
        learner: str,
        seed: int,
        window_seconds: float,
        session_minutes: float,
        gate: Gate,
        learner_options: dict[str, Any],
        learner_version: int | None = None,
    ) -> SessionMachine:
        space = get_protocol(protocol).space(personality)
        engine = Engine.create(
            space,
            learner,
            generator(seed),
            window_seconds=window_seconds,
            gate=gate,
            learner_version=learner_version,
            **learner_options,
        )
        return cls(
            protocol=protocol,
            personality=personality,
            window_seconds=float(window_seconds),
            session_seconds=float(session_minutes) * 60.0,
            engine=engine,
            scored_by_pose=get_protocol(protocol).reward == "pose",
            seed=seed,
        )

    # --- time ------------------------------------------------------------------------

    def active_seconds(self, at: float) -> float:
        """Session time at ``at``: seconds since the start, pauses left out."""
        assert self.started is not None
        paused = self.paused_total
        if self.paused_since is not None:
            paused += at - self.paused_since
        return max(0.0, at - self.started - paused)

    def elapsed(self, now: float | None = None) -> float:
        """Session time reached: at ``now`` while running live, else at the session's clock."""
        if self.started is None:
            return 0.0
        at = now if now is not None and self.status == "running" else self.clock
        assert at is not None
        return min(self.active_seconds(at), self.session_seconds)

    def _wall(self, active: float) -> float:
        """When (in clock time) the running session reaches ``active`` seconds."""
        assert self.started is not None
        return self.started + self.paused_total + active

    def window_bounds(self, index: int) -> tuple[float, float]:
        start = index * self.window_seconds
        return start, min(start + self.window_seconds, self.session_seconds)

    def _past_end(self, at: float) -> bool:
        return self.status == "running" and self.active_seconds(at) >= self.session_seconds - 1e-9

    def _before_pause(self, occurred_at: str) -> bool:
        """Whether a paused session's exercise occurred before the pause (by the event's time)."""
        if self.paused_since is None:
            return False
        return _seconds(datetime.fromisoformat(occurred_at)) < self.paused_since - 1e-6

    def _check_time(self, at: float) -> None:
        if self.clock is not None and at < self.clock - 1e-6:
            raise TimeWentBackwards(
                f"{_at(at).isoformat()} is before the session's clock "
                f"({_at(self.clock).isoformat()}): time cannot go backwards"
            )

    # --- the log ---------------------------------------------------------------------

    def _emit(self, type: str, at: float, data: dict[str, Any], *, input: bool = False) -> None:
        self.entries.append(Entry(type, _at(at), data, input))

    def _take(self) -> list[Entry]:
        entries, self.entries = self.entries, []
        return entries

    def _behaviour_entry(self, at: float, reason: str) -> None:
        behaviour = self.engine.behaviour
        self.behaviour_version += 1
        self._emit(
            "behaviour_changed",
            at,
            {
                "version": self.behaviour_version,
                "behaviour": self.engine.space.as_dict(behaviour),
                "trial": self.engine.trial,
                "reason": reason,
                "active_seconds": self.active_seconds(at),
            },
        )

    def _closes_at(self, end: float, *, late: bool) -> float:
        """The session time at which a window ending at ``end`` is closed.

        ``late``: a behaviour scored by motion capture waits LATE_SECONDS for the frames
        still on their way (app/adaptation/pose.py); only the server's clock and the frames'
        own entries wait, every other input closes it at its end.
        """
        return end + (LATE_SECONDS if late and self.scored_by_pose else 0.0)

    def _advance(self, at: float, *, late: bool = False) -> None:
        """Close every window that ended by ``at``; finish at the session's length."""
        while self.status == "running":
            start, end = self.window_bounds(self.window_index)
            if self.active_seconds(at) < self._closes_at(end, late=late) - 1e-9:
                return
            self._close_window(start, end, self._wall(end))

    def _close_window(self, start: float, end: float, at: float) -> None:
        before = self.engine.behaviour
        adapting = self.engine.adapting
        score: dict[str, Any] = {}
        schedule = get_protocol(self.protocol).schedule
        context = (
            None
            if schedule is None or self.seed is None
            else schedule(self.seed, self.window_index)
        )
        if self.scored_by_pose:
            pose = BehaviourScore.from_json(self.window_pose)
            scored = pose.covers(end - start)
            outcome = self.engine.close_window(
                exercises=0,
                start=start,
                end=end,
                score=pose.reward() or 0.0,
                scored=scored,
                context=context,
            )
            score = {
                "movement_mm": pose.movement_mm,
                "gaze_fraction": pose.gaze_fraction,
                "pose_points": pose.points,
            }
            self.window_pose = BehaviourScore().to_json()
        else:
            outcome = self.engine.close_window(
                exercises=self.window_exercises, start=start, end=end, context=context
            )
        self._emit(
            "window_closed",
            at,
            {
                **outcome.to_json(),
                "behaviour": self.engine.space.as_dict(outcome.behaviour),
                **score,
            },
        )
        if outcome.iteration is not None:
            self._emit(
                "learner_iteration",
                at,
                {"learner": self.engine.learner.name, "window": outcome.index, **outcome.iteration},
            )
        if outcome.adapting != adapting:
            self._emit(
                "adaptation_gated",
                at,
                {"adapting": outcome.adapting, "message": outcome.gate_message},
            )
        self.window_index += 1
        self.window_exercises = 0
        if end >= self.session_seconds - 1e-9:
            self.status = "finished"
            self._emit("finished", at, {"reason": "session length reached"})
            return
        if self.engine.behaviour != before:
            reason = "trial" if self.engine.trial else "holding"
            self._behaviour_entry(at, reason)

    # --- inputs ----------------------------------------------------------------------

    def _require(self, *statuses: str, doing: str) -> None:
        if self.status not in statuses:
            raise SessionStateError(f"cannot {doing}: the session is {self.status}")

    @_atomic
    def start(self, at: datetime) -> list[Entry]:
        self._require("created", doing="start")
        t = _seconds(at)
        self.status, self.started, self.clock = "running", t, t
        self._emit("started", t, {}, input=True)
        self._behaviour_entry(t, "start")
        return self._take()

    @_atomic
    def exercise(
        self, at: datetime, count: int, weight_grams: float | None, occurred_at: str
    ) -> tuple[list[Entry], bool]:
        """Count exercises; returns the entries and whether they were counted.

        ``occurred_at`` is the time the scale reported, kept as given: it differs from
        ``at`` when a live event arrived late and counts in the window now running. A paused
        session counts one that occurred before the pause in the window the pause holds open:
        the patient did it while the session ran; it is only late.
        """
        self._require("running", "paused", doing="count exercises")
        t = _seconds(at)
        self._check_time(t)
        if self.status != "running" and not self._before_pause(occurred_at):
            return [], False
        if self._past_end(t):
            # Too late to count, but it tells the time: the session has reached its end.
            return self.tick(at, source="scale"), False
        self._advance(t)
        self.clock = t
        self.window_exercises += count
        self.exercise_total += count
        self._emit(
            "exercise_counted",
            t,
            {
                "count": count,
                "weight_grams": weight_grams,
                "occurred_at": occurred_at,
                "window": self.window_index,
                "active_seconds": self.active_seconds(t),
                "exercise_total": self.exercise_total,
            },
            input=True,
        )
        return self._take(), True

    @_atomic
    def pose(self, at: datetime, data: dict[str, Any]) -> list[Entry]:
        """Motion capture's 5 Hz points (app/adaptation/pose.py): each counts for the behaviour
        running at its time; ``data["points"]`` are [t, hx, hy, hh, rx, ry, rh], in order.

        A point at or after a behaviour's end closes it (the stream has moved on); a point
        before the open behaviour began (``pose_open_since``) is refused as late.
        """
        self._require("running", doing="take motion-capture samples")
        if not self.scored_by_pose:
            raise SessionStateError(f"protocol {self.protocol} is not scored by motion capture")
        t = _seconds(at)
        self._check_time(t)
        for point in data["points"]:
            if point[0] < self.pose_open_since() - 1e-6:
                raise SessionStateError("late: the behaviour of a motion-capture point is closed")
            if self.last_pose is not None and point[0] <= self.last_pose[0]:
                raise SessionStateError("motion-capture points must come in time order")
            self._advance(point[0])
            if self.status != "running":
                break  # the session ended before it: the end closed the last behaviour
            before = None if self.last_pose is None else Sample.from_point(self.last_pose)
            score = BehaviourScore.from_json(self.window_pose)
            score.add(Sample.from_point(point), before)
            self.window_pose, self.last_pose = score.to_json(), list(point)
        self._advance(t, late=True)
        self.clock = max(self.clock or t, t)
        self._emit("pose_sampled", t, data, input=True)
        return self._take()

    @_atomic
    def tick(self, at: datetime, *, source: str) -> list[Entry]:
        """Time has passed: close the windows that ended. Nothing to log if none did."""
        self._require("running", "paused", doing="move the clock")
        t = _seconds(at)
        self._check_time(t)
        # The server's own clock leaves motion capture's late frames time to arrive.
        late = source == "server"
        closes = self._closes_at(self.window_bounds(self.window_index)[1], late=late)
        if self.status == "paused" or self.active_seconds(t) < closes - 1e-9:
            if source == "client":
                self.clock = t
                self._emit("clock", t, {"source": source}, input=True)
            return self._take()
        self.clock = t
        self._emit("clock", t, {"source": source}, input=True)
        entries = self._take()
        self._advance(t, late=late)
        return entries + self._take()

    @_atomic
    def pause(self, at: datetime) -> list[Entry]:
        self._require("running", doing="pause")
        t = _seconds(at)
        self._check_time(t)
        if self._past_end(t):
            return self.tick(at, source="clinician")  # it ended before it could be paused
        self._advance(t)
        self.status, self.paused_since, self.clock = "paused", t, t
        self._emit("paused", t, {"active_seconds": self.active_seconds(t)}, input=True)
        return self._take()

    @_atomic
    def resume(self, at: datetime) -> list[Entry]:
        self._require("paused", doing="resume")
        t = _seconds(at)
        self._check_time(t)
        assert self.paused_since is not None
        self.paused_total += t - self.paused_since
        self.status, self.paused_since, self.clock = "running", None, t
        self._emit("resumed", t, {"active_seconds": self.active_seconds(t)}, input=True)
        return self._take()

    @_atomic
    def stop(self, at: datetime, reason: str) -> list[Entry]:
        self._require("running", "paused", doing="stop")
        t = _seconds(at)
        self._check_time(t)
        if self.status == "paused":
            # Stopping a paused session ends it where it was paused: no time passes.
            assert self.paused_since is not None
            self.paused_total += t - self.paused_since
            self.status, self.paused_since = "running", None
        self._advance(t)
        if self.status == "running":
            start, _ = self.window_bounds(self.window_index)
            end = self.active_seconds(t)
            if end > start + 1e-9:
                self._close_window(start, end, t)
            self.status = "finished"
        self.clock = t
        self._emit(
            "stopped", t, {"reason": reason, "active_seconds": self.active_seconds(t)}, input=True
        )
        return self._take()

    @_atomic
    def abort(self, at: datetime, reason: str) -> list[Entry]:
        self._require("created", "running", "paused", doing="abort")
        t = _seconds(at)
        self.status, self.clock = "aborted", max(t, self.clock or t)
        self._emit("aborted", t, {"reason": reason}, input=True)
        return self._take()

    def _set_control(
        self,
        at: datetime,
        type: str,
        data: dict,
        forced: Callable[[], Behaviour | None],
        control: str,
    ) -> list[Entry]:
        self._require("running", "paused", doing="change the robot's behaviour")
        t = _seconds(at)
        self._check_time(t)
        self._advance(t)
        self._require("running", "paused", doing="change the robot's behaviour")
        self.clock = t
        before = self.engine.behaviour
        self.engine.force(forced())
        self.control = control
        self._emit(type, t, data, input=True)
        if self.engine.behaviour != before:
            self._behaviour_entry(t, control)
        return self._take()

    @_atomic
    def override(self, at: datetime, parameters: dict[str, int | float]) -> list[Entry]:
        """A clinician sets some parameters by hand; learning waits until it is cleared."""
        unknown = set(parameters) - set(self.engine.space.names)
        if unknown:
            raise AdaptationError(
                f"unknown parameters {sorted(unknown)}; this session has "
                f"{', '.join(self.engine.space.names)}"
            )

        def merged() -> Behaviour:
            current = self.engine.space.as_dict(self.engine.behaviour)
            return self.engine.space.check({**current, **parameters})

        return self._set_control(
            at, "clinician_override", {"parameters": parameters}, merged, "override"
        )

    @_atomic
    def clear_override(self, at: datetime) -> list[Entry]:
        if self.control != "override":
            raise SessionStateError("there is no clinician override to clear")
        return self._set_control(at, "override_cleared", {}, lambda: None, "learner")

    @_atomic
    def freeze(self, at: datetime) -> list[Entry]:
        if self.control != "learner":
            raise SessionStateError(f"learning is already paused ({self.control})")
        return self._set_control(at, "learning_frozen", {}, lambda: self.engine.behaviour, "frozen")

    @_atomic
    def unfreeze(self, at: datetime) -> list[Entry]:
        if self.control != "frozen":
            raise SessionStateError("learning is not frozen")
        return self._set_control(at, "learning_unfrozen", {}, lambda: None, "learner")

    @_atomic
    def count_late(self, at: datetime, data: dict[str, Any]) -> list[Entry]:
        """A held exercise a clinician counted after the end: a correction of the total only.

        The windows were scored and the learner moved on without it, so neither changes.
        """
        self._require(*ENDED, doing="count an exercise after the end")
        t = max(_seconds(at), self.clock or _seconds(at))
        self.exercise_total += data["count"]
        counted = {**data, "exercise_total": self.exercise_total}
        self._emit("exercise_counted_late", t, counted, input=True)
        return self._take()

    @_atomic
    def record(
        self,
        at: datetime,
        type: str,
        data: dict[str, Any],
        *,
        before_start: bool = False,
        after_abort: bool = False,
    ) -> list[Entry]:
        """An entry with no effect on the robot: a note, a survey, the scale's health."""
        aborted = self.status == "aborted" and not after_abort
        if aborted or (self.status == "created" and not before_start):
            raise SessionStateError(f"cannot record a {type}: the session is {self.status}")
        t = _seconds(at)
        if self.clock is not None:
            t = max(t, self.clock)
        self._emit(type, t, data, input=True)
        return self._take()

    # --- state -----------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        self._written = {
            "protocol": self.protocol,
            "personality": self.personality,
            "window_seconds": self.window_seconds,
            "session_seconds": self.session_seconds,
            "status": self.status,
            "started": self.started,
            "paused_since": self.paused_since,
            "paused_total": self.paused_total,
            "clock": self.clock,
            "window_index": self.window_index,
            "window_exercises": self.window_exercises,
            "exercise_total": self.exercise_total,
            "behaviour_version": self.behaviour_version,
            "control": self.control,
            "scored_by_pose": self.scored_by_pose,
            "window_pose": self.window_pose,
            "last_pose": self.last_pose,
            # A snapshot from before the seed was kept has none: it stays as it was stored.
            **({} if self.seed is None else {"seed": self.seed}),
            "engine": self.engine.to_json(),
        }
        return self._written

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SessionMachine:
        fields = dict(data)
        engine = Engine.from_json(fields.pop("engine"))
        return cls(engine=engine, **fields)

    @property
    def ended(self) -> bool:
        return self.status in ENDED

    def current_behaviour(self) -> Behaviour:
        """What the robot does now: before the start, where it starts; after the end, what it
        did last. Reading it never opens a window."""
        if self.status == "created" or (self.ended and self.engine.last is None):
            return self.engine.learner.start
        if self.ended:
            assert self.engine.last is not None
            return self.engine.last
        return self.engine.behaviour

    def current_trial(self) -> bool:
        """Whether the robot is running a learner's trial now."""
        return self.status in ("running", "paused") and self.engine.trial

    def clock_time(self) -> datetime | None:
        """The session's clock: the time of the last input it took."""
        return None if self.clock is None else _at(self.clock)

    def pose_open_since(self) -> float:
        """The earliest capture time a frame can still count at: the open behaviour's start
        (after a pause within it, its start moved on by the pause: frames from before a pause
        that arrive after it are late)."""
        assert self.started is not None
        return max(self.started, self._wall(self.window_bounds(self.window_index)[0]))

    def window_end_at(self) -> datetime | None:
        """When the running window will close, if the session keeps running."""
        if self.status != "running":
            return None
        return _at(self._wall(self.window_bounds(self.window_index)[1]))


def machine_for(created: dict[str, Any]) -> SessionMachine:
    """A fresh machine for the ``created`` entry of a log."""
    settings = created["settings"]
    return SessionMachine.create(
        protocol=created["protocol"],
        personality=created["personality"],
        learner=created["learner"],
        seed=created["seed"],
        window_seconds=settings["window_seconds"],
        session_minutes=settings["session_minutes"],
        gate=Gate(
            mode=settings["gate"],
            threshold=settings["threshold"],
            fraction=settings["gate_fraction"],
        ),
        learner_options=created["learner_options"],
        # A log from before learner versions replays with every learner's version 1.
        learner_version=created.get("learner_version", 1),
    )

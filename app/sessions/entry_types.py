"""Every kind of session log entry, defined once: who sends it, what it does, how it reads.

The machine's inputs and replaying a log, the service's controls, the timeline's and the
report's marks, the ends of a session, GET /api/event-types and the checks of an imported log
(app/reports/import_rules.py) are all read from here. An input has a handler (how the machine
takes it) and the schema its endpoint validates it with; the others the machine derives.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from pydantic import BaseModel

from app.adaptation.errors import AdaptationError
from app.sessions.machine import Entry, SessionMachine, machine_for
from app.sessions.schemas import (
    At,
    ClockIn,
    ExerciseEventIn,
    HeldDecision,
    HeldEventIn,
    MocapHealthIn,
    NoteIn,
    OverrideIn,
    PoseBatchIn,
    PoseHeldIn,
    RobotStatusIn,
    ScaleHealthIn,
    Sender,
    SessionSettingsIn,
    StopIn,
    SurveyIn,
)

Handler = Callable[[SessionMachine, datetime, dict[str, Any]], list[Entry]]
Made = Callable[[dict[str, Any], datetime], Any]


def _as_sent(data: dict[str, Any], _at: datetime) -> dict[str, Any]:
    return data


@dataclass(frozen=True)
class Schema:
    """How the API validates an input: the model its endpoint reads (an endpoint taking a
    batch reads a list of them), and the body a logged entry was made of (None: the entry
    holds only what the server derived, which replaying the log checks)."""

    model: type[BaseModel]
    made_of: Made | None = _as_sent

    def check(self, data: dict[str, Any], at: datetime) -> BaseModel | None:
        """The logged entry's body validated as the endpoint validated it (ValidationError)."""
        return None if self.made_of is None else self.model.model_validate(self.made_of(data, at))


@dataclass(frozen=True)
class EntryType:
    """One kind of log entry."""

    name: str
    label: str  # what a clinician calls it
    sent_by: Sender
    handler: Handler | None = None  # an input's: how the machine takes it (and replays it)
    schema: Schema | None = None  # an input's: what its endpoint validates
    action: str | None = None  # the clinician's control that sends it (service.act)
    needs_time: bool = False  # a simulated session must say when it happens
    ends_session: bool = False
    marks_timeline: bool = False

    @property
    def input(self) -> bool:
        return self.handler is not None

    def apply(self, machine: SessionMachine, at: datetime, data: dict[str, Any]) -> list[Entry]:
        """Feed this input to the machine; the entries it causes, its own among them."""
        if self.handler is None:
            raise AdaptationError(f"{self.name!r} is not an input entry")
        return self.handler(machine, at, data)

    def to_json(self) -> dict[str, Any]:
        return {
            "type": self.name,
            "label": self.label,
            "sent_by": self.sent_by,
            "ends_session": self.ends_session,
            "marks_timeline": self.marks_timeline,
        }


def _record(
    name: str, *, before_start: bool = False, after_abort: bool = False, **kind: Any
) -> EntryType:
    """An entry with no effect on the robot, kept in the log (notes, the scale's health...)."""

    def handler(machine: SessionMachine, at: datetime, data: dict[str, Any]) -> list[Entry]:
        return machine.record(at, name, data, before_start=before_start, after_abort=after_abort)

    return EntryType(name, handler=handler, **kind)


def _created_settings(data: dict[str, Any], _at: datetime) -> Any:
    settings = data.get("settings")
    if isinstance(settings, dict) and isinstance(settings.get("prior"), dict):
        # The log records where the prior came from; the request named only its source.
        settings = {**settings, "prior": settings["prior"].get("source")}
    return settings


def _exercise_sent(data: dict[str, Any], at: datetime) -> dict[str, Any]:
    # The log keeps what the machine needs; the key and the bridge's fields are the row's.
    return {
        "id": "imported",
        "occurred_at": data.get("occurred_at") or at.isoformat(),
        "count": data.get("count"),
        "weight_grams": data.get("weight_grams"),
    }


def _ending_sent(data: dict[str, Any], _at: datetime) -> dict[str, Any]:
    return {"reason": data.get("reason")}


def _created_again(_machine: SessionMachine, _at: datetime, _data: dict[str, Any]) -> list:
    raise AdaptationError("'created' is not an input entry")


def _exercise(machine: SessionMachine, at: datetime, data: dict[str, Any]) -> list[Entry]:
    return machine.exercise(at, data["count"], data["weight_grams"], data["occurred_at"])[0]


def _counted_late_sent(data: dict[str, Any], _at: datetime) -> dict[str, Any]:
    # The held event as the bridge sent it; who counted it and the new total are the server's.
    return {k: data[k] for k in ("id", "count", "weight_grams", "occurred_at") if k in data}


def _count_late(machine: SessionMachine, at: datetime, data: dict[str, Any]) -> list[Entry]:
    # What the clinician counted, as logged (the total is the machine's own, recomputed).
    fields = ("id", "count", "weight_grams", "occurred_at", "by")
    return machine.count_late(at, {k: data[k] for k in fields})


def _control(name: str, label: str, action: str, handler: Handler | None = None, **kind: Any):
    """A clinician's control; unless told, the machine's method named as the control is."""

    def by_name(machine: SessionMachine, at: datetime, _data: dict[str, Any]) -> list[Entry]:
        return getattr(machine, action)(at)

    kind.setdefault("schema", Schema(At, made_of=None))  # its time only: the rest is derived
    return EntryType(name, label, "clinician", handler or by_name, action=action, **kind)


def _tick(machine: SessionMachine, at: datetime, data: dict[str, Any]) -> list[Entry]:
    # A clinician's client moves a simulated session's clock; the server a live one's.
    return machine.tick(at, source=data.get("source", "client"))


def _stop(machine: SessionMachine, at: datetime, data: dict[str, Any]) -> list[Entry]:
    return machine.stop(at, data.get("reason") or "stopped by the clinician")


def _abort(machine: SessionMachine, at: datetime, data: dict[str, Any]) -> list[Entry]:
    return machine.abort(at, data.get("reason") or "aborted by the clinician")


def _override(machine: SessionMachine, at: datetime, data: dict[str, Any]) -> list[Entry]:
    return machine.override(at, data["parameters"])


MARK = {"marks_timeline": True}
TYPES = (
    # The first entry of every log: replay builds the machine from it, never feeds it in.
    # POST /sessions takes its settings as SessionCreate.settings.
    EntryType(
        "created",
        "Session created",
        "clinician",
        _created_again,
        schema=Schema(SessionSettingsIn, _created_settings),
    ),
    _control("started", "Session started", "start", needs_time=True),
    # The scale's batch (ExerciseBatchIn) holds one ExerciseEventIn per event.
    EntryType(
        "exercise_counted",
        "Exercise counted",
        "scale",
        _exercise,
        schema=Schema(ExerciseEventIn, _exercise_sent),
    ),
    EntryType(
        "clock",
        "Time passed",
        "server",
        _tick,
        schema=Schema(ClockIn, made_of=None),
        action="clock",
        needs_time=True,
    ),
    _control("paused", "Paused", "pause", **MARK),
    _control("resumed", "Resumed", "resume", **MARK),
    _control(
        "clinician_override",
        "Set by hand",
        "override",
        _override,
        schema=Schema(OverrideIn),
        **MARK,
    ),
    # DELETE .../override takes no body: the machine derives all the entry holds.
    _control("override_cleared", "Back to the learner", "clear_override", schema=None, **MARK),
    _control("learning_frozen", "Learning paused: the behaviour holds", "freeze", **MARK),
    _control("learning_unfrozen", "Learning again", "unfreeze", **MARK),
    _record(
        "note",
        label="Note",
        sent_by="clinician",
        action="note",
        schema=Schema(NoteIn),
        before_start=True,
        **MARK,
    ),
    _record(
        "survey",
        label="Patient's survey",
        sent_by="clinician",
        action="survey",
        schema=Schema(SurveyIn),
        **MARK,
    ),
    _control(
        "stopped", "Stopped", "stop", _stop, schema=Schema(StopIn, _ending_sent), ends_session=True
    ),
    _control(
        "aborted",
        "Aborted",
        "abort",
        _abort,
        schema=Schema(StopIn, _ending_sent),
        ends_session=True,
    ),
    _record(
        "scale_health",
        label="Scale's state",
        sent_by="scale",
        action="scale_health",
        schema=Schema(ScaleHealthIn),
        before_start=True,
    ),
    _record(
        "mocap_health",
        label="Motion capture's state",
        sent_by="mocap",
        action="mocap_health",
        schema=Schema(MocapHealthIn),
        before_start=True,
    ),
    _record(
        "robot_status",
        label="Robot's state",
        sent_by="robot",
        schema=Schema(RobotStatusIn),
        before_start=True,
    ),
    # Events the server would not count, kept for a clinician to accept or discard
    # (app/sessions/held.py); recorded like notes, even before the start and after the end.
    # The bridge's batch (HeldBatchIn) holds one HeldEventIn per event.
    _record(
        "exercise_held",
        label="Exercise held for a decision",
        sent_by="scale",
        schema=Schema(HeldEventIn),
        before_start=True,
        after_abort=True,
    ),
    # Motion-capture frames refused for their time (late, ahead of the clock): the bridge keeps
    # them; a clinician can only discard them (their behaviour was scored without them).
    _record(
        "pose_held",
        label="Motion-capture frames held for a decision",
        sent_by="mocap",
        schema=Schema(PoseHeldIn),
        before_start=True,
        after_abort=True,
    ),
    _record(
        "held_resolved",
        label="Held exercise decided",
        sent_by="clinician",
        schema=Schema(HeldDecision),
        before_start=True,
        after_abort=True,
    ),
    # A held exercise counted once the session had ended: in its total, not in learning.
    EntryType(
        "exercise_counted_late",
        "Exercise counted after the end",
        "clinician",
        _count_late,
        schema=Schema(ExerciseEventIn, _counted_late_sent),
    ),
    # The log keeps the 5 Hz points the server derived from the batch; replay checks them.
    EntryType(
        "pose_sampled",
        "Motion-capture samples",
        "mocap",
        lambda m, at, d: m.pose(at, d),
        schema=Schema(PoseBatchIn, made_of=None),
    ),
    EntryType("behaviour_changed", "The robot's behaviour changed", "server"),
    EntryType("window_closed", "Window closed", "server"),
    EntryType("learner_iteration", "The learner updated", "server"),
    EntryType("adaptation_gated", "Adapting switched on or off", "server", **MARK),
    EntryType("finished", "Session length reached", "server", ends_session=True),
)
ENTRY_TYPES = {t.name: t for t in TYPES}
INPUTS = tuple(t.name for t in TYPES if t.input)
HELD = ("exercise_held", "pose_held", "held_resolved", "exercise_counted_late")
ENDINGS = tuple(t.name for t in TYPES if t.ends_session)
MARKS = tuple(t.name for t in TYPES if t.marks_timeline)
CLINICIAN_MARKS = tuple(t.name for t in TYPES if t.marks_timeline and t.sent_by == "clinician")
ACTIONS = {t.action: t for t in TYPES if t.action is not None}


def apply_input(machine: SessionMachine, type: str, at: datetime, data: dict) -> list[Entry]:
    """Feed one logged input back into a machine: what replaying a log does."""
    if type not in ENTRY_TYPES:
        raise AdaptationError(f"{type!r} is not an input entry")
    return ENTRY_TYPES[type].apply(machine, at, data)


def replay(log: list[Entry]) -> tuple[SessionMachine, list[Entry]]:
    """Rebuild a session from the inputs of its log; returns the machine and every entry."""
    if not log or log[0].type != "created":
        raise AdaptationError("a session log starts with its 'created' entry")
    machine = machine_for(log[0].data)
    entries = [log[0]]
    for entry in log[1:]:
        if entry.type in INPUTS:
            entries.extend(apply_input(machine, entry.type, entry.at, entry.data))
    return machine, entries

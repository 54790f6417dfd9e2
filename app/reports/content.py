"""What a session report says, computed from a session's export document and its log.

Every format (PDF, HTML, CSV, FHIR, the JSON's ``summary``) reads its facts from here, so
the numbers agree between them. Nothing here touches the database or a clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from app.adaptation.learners import LEARNERS
from app.adaptation.protocols import PROTOCOLS
from app.adaptation.space import Parameter, Space
from app.intake.instruments import INSTRUMENTS
from app.sessions.entry_types import CLINICIAN_MARKS
from app.sessions.machine import Entry, SessionMachine
from app.sessions.timeline import timeline

ENDINGS = ("finished", "stopped", "aborted")
# Periods in which a clinician, not the learner, decided the robot's behaviour.
CONTROL_STARTS = {"clinician_override": "override", "learning_frozen": "frozen"}
CONTROL_ENDS = {"override_cleared": "override", "learning_unfrozen": "frozen"}


def parse_time(text: str) -> datetime:
    return datetime.fromisoformat(text)


def entries_of(document: dict[str, Any]) -> list[Entry]:
    """The document's log as the session machine's entries, in order."""
    return [Entry(e["type"], parse_time(e["at"]), e["data"]) for e in document["events"]]


@dataclass(frozen=True)
class Window:
    """One closed adaptation window, with the clock times it ran between."""

    index: int
    start: float
    end: float
    started_at: datetime
    ended_at: datetime
    behaviour: dict[str, int | float]
    trial: bool
    exercises: int
    rate: float
    adjusted_rate: float
    reward: float
    told: bool
    adapting: bool
    threshold: float | None
    # Scored by motion capture (Mitsunaga 2008): the body signals behind the reward.
    movement_mm: float | None = None
    gaze_fraction: float | None = None


@dataclass(frozen=True)
class Period:
    """A stretch of session time: a trial, a clinician's control."""

    start: float
    end: float
    kind: str


@dataclass(frozen=True)
class Mark:
    """A clinician's action or note, at a session time and a clock time."""

    type: str
    at: datetime
    active_seconds: float | None  # None: before the session started
    data: dict[str, Any]


@dataclass
class SessionClock:
    """Session time (pauses left out) against clock time, from the log's start and pauses."""

    # (session seconds, clock seconds) at which each running stretch began, and its end.
    stretches: list[tuple[float, float, float | None]] = field(default_factory=list)
    limit: float = float("inf")

    @classmethod
    def of(cls, entries: list[Entry], session_seconds: float) -> SessionClock:
        clock = cls(limit=session_seconds)
        for entry in entries:
            t = entry.at.timestamp()
            if entry.type in ("started", "resumed"):
                active = 0.0 if entry.type == "started" else float(entry.data["active_seconds"])
                clock.stretches.append((active, t, None))
            elif entry.type in ("paused", "stopped", "finished", "aborted") and clock.stretches:
                active, began, end = clock.stretches[-1]
                if end is None:
                    clock.stretches[-1] = (active, began, t)
        return clock

    def active_at(self, at: datetime) -> float | None:
        """Session seconds at clock time ``at``; None before the start."""
        t = at.timestamp()
        reached = None
        for active, began, end in self.stretches:
            if t < began - 1e-9:
                break
            stop = t if end is None else min(t, end)
            reached = active + max(0.0, stop - began)
        return None if reached is None else min(reached, self.limit)


@dataclass
class SessionContent:
    """Everything a report shows about one session, as numbers and plain values."""

    document: dict[str, Any]
    entries: list[Entry]
    machine: SessionMachine
    space: Space
    session_id: int
    patient_code: str
    birth_year: int | None
    intake: dict[str, Any]
    instrument_title: str
    protocol: str
    protocol_title: str
    learner: str
    learner_line: str
    clock: str
    personality: str
    status: str
    settings: dict[str, Any]
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    ended_by: str | None  # "finished" (length reached), "stopped", "aborted"
    end_reason: str | None
    active_seconds: float
    session_seconds: float
    paused_seconds: float
    exercise_total: int
    windows: list[Window]
    segments: list[dict[str, Any]]
    seconds_at_level: dict[str, dict[str, float]]
    trials: list[Period]
    controls: list[Period]
    pauses: list[float]  # session seconds at which the session was paused
    marks: list[Mark]
    learner_summary: dict[str, Any]
    survey: dict[str, Any] | None
    learned: dict[str, float] | None = None  # continuous parameters: mean of the last quarter
    # Held by the scale bridge and counted by a clinician after the end: in the total only.
    exercises_counted_late: int = 0

    # --- derived facts -------------------------------------------------------------------

    @property
    def ran(self) -> bool:
        """Whether the robot ever ran: the session started."""
        return self.started_at is not None

    @property
    def scored_by_pose(self) -> bool:
        """Whether motion capture, not exercises, scored the behaviours (Mitsunaga 2008)."""
        return self.machine.scored_by_pose

    def pose_scores(self) -> tuple[int, float | None]:
        """Behaviours the learner was told about, and their mean reward."""
        told = [w.reward for w in self.windows if w.told]
        return len(told), (sum(told) / len(told) if told else None)

    @property
    def exercises_in_windows(self) -> int:
        return sum(w.exercises for w in self.windows)

    @property
    def exercises_in_open_window(self) -> int:
        """Exercises of a window that never closed (the session was aborted, or runs on)."""
        return self.exercise_total - self.exercises_in_windows - self.exercises_counted_late

    @property
    def per_minute(self) -> float | None:
        if self.active_seconds <= 0:
            return None
        return self.exercise_total / (self.active_seconds / 60.0)

    def per_window(self) -> dict[str, float] | None:
        if not self.windows:
            return None
        counts = [w.exercises for w in self.windows]
        return {"mean": sum(counts) / len(counts), "min": min(counts), "max": max(counts)}

    def settled(self) -> list[dict[str, Any]] | None:
        """The behaviour the robot settled on: its last closed window's; None if it never ran."""
        if not self.ran:
            return None
        return self.space.describe(self.machine.current_behaviour())

    def settled_levels(self) -> dict[str, int | float] | None:
        described = self.settled()
        if described is None:
            return None
        return {d["name"]: d["level"] if d["level"] is not None else d["value"] for d in described}

    def preference(self) -> dict[str, list[float]] | None:
        """Thompson sampling's final posterior that each level is the patient's preferred."""
        value = self.learner_summary.get("preference")
        return value if isinstance(value, dict) else None

    def preferred_by_learner(self) -> dict[str, int] | None:
        """Per parameter, the level Thompson sampling thinks most probably preferred."""
        preference = self.preference()
        if preference is None:
            return None
        return {
            name: max(range(len(p)), key=lambda i, p=p: p[i]) + 1 for name, p in preference.items()
        }

    def label(self, name: str, value: Any) -> str:
        parameter = self.space[name]
        return str(parameter.describe(parameter.check(value))["label"])

    def parameter(self, name: str) -> Parameter:
        return self.space[name]

    def survey_against_learned(self) -> list[dict[str, Any]]:
        """Per parameter: what the patient said they preferred beside what the robot learned."""
        settled = self.settled_levels() or {}
        learned = self.preferred_by_learner() or {}
        stated = (self.survey or {}).get("preferred") or {}
        acceptable = (self.survey or {}).get("acceptable") or {}
        rows = []
        for p in self.space.parameters:
            row: dict[str, Any] = {
                "parameter": p.name,
                "title": p.title,
                "stated": stated.get(p.name),
                "settled": settled.get(p.name),
                "learner_preferred": learned.get(p.name),
            }
            if self.learned is not None and p.name in self.learned:
                # Mitsunaga 2008 Table II / Fig. 4-5: the mean over the last quarter against
                # the stated preference and acceptable interval.
                value, band = self.learned[p.name], acceptable.get(p.name)
                row["learned"] = value
                row["acceptable"] = band
                row["within"] = None if band is None else band[0] <= value <= band[1]
            # Agreeing is landing in the stated value's bin: the same level, or within the
            # same step-wide range of a continuous parameter.
            row["agrees"] = (
                None
                if row["stated"] is None or row["settled"] is None
                else p.bin_key(row["stated"]) == p.bin_key(row["settled"])
            )
            rows.append(row)
        return rows

    def summary(self) -> dict[str, Any]:
        """The headline facts as JSON: the same numbers the PDF and HTML show."""
        settled = self.settled()
        return {
            "status": self.status,
            "ended_by": self.ended_by,
            "started_at": iso(self.started_at),
            "ended_at": iso(self.ended_at),
            "active_seconds": self.active_seconds,
            "paused_seconds": self.paused_seconds,
            "exercise_total": self.exercise_total,
            "exercises_per_minute": self.per_minute,
            "windows": len(self.windows),
            "exercises_in_windows": self.exercises_in_windows,
            "exercises_in_open_window": self.exercises_in_open_window,
            "exercises_counted_late": self.exercises_counted_late,
            "exercises_per_window": self.per_window(),
            "settled_behaviour": settled,
            "learner_best": self.learner_summary.get("best"),
            "learner_preference": self.preference(),
            "survey_against_learned": self.survey_against_learned(),
            "seconds_at_level": self.seconds_at_level,
            "clinician_overrides": sum(1 for m in self.marks if m.type == "clinician_override"),
            "notes": sum(1 for m in self.marks if m.type == "note"),
            "windows_table": [
                {
                    "index": w.index,
                    "start": w.start,
                    "end": w.end,
                    "behaviour": w.behaviour,
                    "trial": w.trial,
                    "exercises": w.exercises,
                    "rate": w.rate,
                    "reward": w.reward,
                    "told": w.told,
                    "adapting": w.adapting,
                }
                for w in self.windows
            ],
        }


def iso(at: datetime | None) -> str | None:
    return None if at is None else at.isoformat()


def _windows(entries: list[Entry]) -> list[Window]:
    windows = []
    opened: datetime | None = None
    for entry in entries:
        if entry.type == "started":
            opened = entry.at
        elif entry.type == "window_closed":
            d = entry.data
            windows.append(
                Window(
                    index=d["index"],
                    start=d["start"],
                    end=d["end"],
                    started_at=opened or entry.at,
                    ended_at=entry.at,
                    behaviour=d["behaviour"],
                    trial=d["trial"],
                    exercises=d["exercises"],
                    rate=d["rate"],
                    adjusted_rate=d["adjusted_rate"],
                    reward=d["reward"],
                    told=d["told"],
                    adapting=d["adapting"],
                    threshold=d.get("threshold"),
                    movement_mm=d.get("movement_mm"),
                    gaze_fraction=d.get("gaze_fraction"),
                )
            )
            # The next window opens as this one closes (in clock time: a pause inside it
            # only makes it last longer).
            opened = entry.at
    return windows


def _controls(entries: list[Entry], clock: SessionClock, elapsed: float) -> list[Period]:
    periods = []
    since: tuple[float, str] | None = None
    for entry in entries:
        if entry.type in CONTROL_STARTS and since is None:
            since = (clock.active_at(entry.at) or 0.0, CONTROL_STARTS[entry.type])
        elif entry.type in CONTROL_ENDS and since is not None:
            periods.append(Period(since[0], clock.active_at(entry.at) or 0.0, since[1]))
            since = None
    if since is not None:
        periods.append(Period(since[0], elapsed, since[1]))
    return periods


# The clinician's marks on the timeline; the survey has a section of its own.
MARKED = tuple(m for m in CLINICIAN_MARKS if m != "survey")


def content_of(document: dict[str, Any]) -> SessionContent:
    """The report's content for an export document (see service.session_document)."""
    entries = entries_of(document)
    state = document["state"]
    machine = SessionMachine.from_json(state)
    space = machine.engine.space
    session = document["session"]
    elapsed = float(session["active_seconds"])
    clock = SessionClock.of(entries, machine.session_seconds)
    drawn = timeline(space, entries, elapsed)
    started = next((e.at for e in entries if e.type == "started"), None)
    # The first ending counts: a stop that comes after the length was reached ends nothing.
    ending = next((e for e in entries if e.type in ENDINGS), None)
    windows = _windows(entries)
    paused = machine.paused_total
    if machine.paused_since is not None and machine.clock is not None:
        paused += machine.clock - machine.paused_since
    intake = document["intake"]
    instrument = INSTRUMENTS.get(intake["instrument"])
    protocol = PROTOCOLS.get(session["protocol"])
    learner = LEARNERS.get(session["learner"])
    survey = document.get("survey")
    return SessionContent(
        document=document,
        entries=entries,
        machine=machine,
        space=space,
        session_id=session["id"],
        patient_code=document["patient"]["code"],
        birth_year=document["patient"].get("birth_year"),
        intake=intake,
        instrument_title=instrument.title if instrument else intake["instrument"],
        protocol=session["protocol"],
        protocol_title=protocol.title if protocol else session["protocol"],
        learner=session["learner"],
        learner_line=learner.summary_line if learner else "",
        clock=session["clock"],
        personality=session["personality"],
        status=session["status"],
        settings=session["settings"],
        created_at=parse_time(session["created_at"]),
        started_at=started,
        ended_at=ending.at if ending is not None else None,
        ended_by=None if ending is None else ending.type,
        end_reason=None if ending is None else ending.data.get("reason"),
        active_seconds=elapsed,
        session_seconds=machine.session_seconds,
        paused_seconds=paused,
        exercise_total=int(session["exercise_total"]),
        windows=windows,
        segments=drawn["segments"],
        seconds_at_level=drawn["seconds_at_level"],
        trials=[Period(w.start, w.end, "trial") for w in windows if w.trial],
        controls=_controls(entries, clock, elapsed),
        pauses=[float(e.data["active_seconds"]) for e in entries if e.type == "paused"],
        marks=[
            Mark(e.type, e.at, clock.active_at(e.at), e.data) for e in entries if e.type in MARKED
        ],
        learner_summary=document["learner_summary"],
        survey=survey,
        learned=drawn["learned"],
        exercises_counted_late=sum(
            int(e.data["count"]) for e in entries if e.type == "exercise_counted_late"
        ),
    )

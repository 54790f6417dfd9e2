"""Tidy tables of sessions for analysis: windows, events, sessions, and a data dictionary.

One row per window, one row per log entry, one row per session; every column is explained
in data_dictionary.csv with its type and unit. The same tables serve one session's export
and a study's (rows of many sessions, told apart by session_id and patient_code).
"""

from __future__ import annotations

import csv
import io
import json
import tempfile
import zipfile
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from app.adaptation.protocols import PROTOCOLS
from app.adaptation.space import Parameter
from app.reports.content import SessionClock, SessionContent, Window
from app.reports.privacy import shareable, shareable_reason

FILES = ("sessions.csv", "windows.csv", "events.csv", "data_dictionary.csv")


@dataclass(frozen=True)
class Column:
    """A column of one of the tables: what it holds, in which unit, and how to fill it."""

    name: str
    type: str  # integer, number, boolean, text, timestamp, json
    unit: str
    description: str
    value: Callable[..., Any]


# A text cell starting with one of these is run as a formula by spreadsheets (OWASP, "CSV
# Injection"): it is written after a single quote, which they show as plain text.
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def neutralised(text: str) -> str:
    """``text`` as a spreadsheet shows it and never runs it: "'" before a formula's start."""
    return "'" + text if text.startswith(FORMULA_STARTS) else text


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):  # numbers are numbers, -1.5 included
        return str(value)
    if isinstance(value, datetime):
        return value.isoformat()
    if isinstance(value, dict | list):
        return neutralised(json.dumps(value, sort_keys=True))
    return neutralised(str(value))


# --- the parameters, as columns -----------------------------------------------------------


def known_parameters(extra: Iterable[Parameter] = ()) -> list[Parameter]:
    """Every parameter any protocol has, by name, in the registry's order: the columns are
    the same whichever sessions are exported. Level 1 of a parameter may be a different
    physical value for extroverts and introverts (Tapus 2008, Table III): the value columns
    say which."""
    seen: dict[str, Parameter] = {}
    for protocol in PROTOCOLS.values():
        for personality in ("extrovert", "introvert"):
            for parameter in protocol.space(personality).parameters:
                seen.setdefault(parameter.name, parameter)
    for parameter in extra:
        seen.setdefault(parameter.name, parameter)
    return list(seen.values())


def _unit_slug(unit: str) -> str:
    return unit.replace("/", "_per_").replace(" ", "_")


def _behaviour_columns(
    parameters: list[Parameter],
    what: str,
    get: Callable[..., dict[str, Any] | None],
    prefix: str = "",
) -> list[Column]:
    """Level, label and (where the level has one) physical value of each parameter."""

    def level(name: str) -> Callable[..., Any]:
        def read(content: SessionContent, *args: Any) -> Any:
            levels = get(content, *args) or {}
            return levels.get(name)

        return read

    def label(name: str) -> Callable[..., Any]:
        def read(content: SessionContent, *args: Any) -> Any:
            value = (get(content, *args) or {}).get(name)
            if value is None or name not in content.space.names:
                return None
            return content.label(name, value)

        return read

    def physical(name: str) -> Callable[..., Any]:
        def read(content: SessionContent, *args: Any) -> Any:
            value = (get(content, *args) or {}).get(name)
            if value is None or name not in content.space.names:
                return None
            parameter = content.space[name]
            return parameter.describe(parameter.check(value))["value"]

        return read

    columns = []
    for p in parameters:
        kind, unit, words = p.recorded_as()
        columns.append(
            Column(
                f"{prefix}{p.name}_level",
                kind,
                unit,
                f"{p.title}: {what}, {words}; "
                "empty if the session's protocol has no such parameter",
                level(p.name),
            )
        )
        columns.append(
            Column(
                f"{prefix}{p.name}_label",
                "text",
                "",
                f"{p.title}: {what}, in words (e.g. '{p.format(p.initial)}')",
                label(p.name),
            )
        )
        if p.unit:
            columns.append(
                Column(
                    f"{prefix}{p.name}_{_unit_slug(p.unit)}",
                    "number",
                    p.unit,
                    f"{p.title}: {what}, the level's physical value in {p.unit} (it depends on "
                    "the parameter set: extrovert and introvert levels differ)",
                    physical(p.name),
                )
            )
    return columns


# --- the tables ---------------------------------------------------------------------------


def _stated(content: SessionContent) -> dict[str, Any] | None:
    return (content.survey or {}).get("preferred")


def session_columns(parameters: list[Parameter]) -> list[Column]:
    def intake(key: str) -> Callable[..., Any]:
        return lambda c: c.intake.get(key)

    return [
        Column(
            "session_id",
            "integer",
            "",
            "the session's id on the exporting server",
            lambda c: c.session_id,
        ),
        Column(
            "patient_code",
            "text",
            "",
            "the clinic's pseudonymous patient code (never a name)",
            lambda c: c.patient_code,
        ),
        Column(
            "birth_year",
            "integer",
            "year",
            "the patient's year of birth, if recorded",
            lambda c: c.birth_year,
        ),
        Column(
            "protocol",
            "text",
            "",
            "the protocol the session ran (tapus-exp1: style, distance, speed; tapus-exp2: voice, "
            "distance, speed)",
            lambda c: c.protocol,
        ),
        Column(
            "personality",
            "text",
            "",
            "the parameter set, from the intake: extrovert or introvert",
            lambda c: c.personality,
        ),
        Column(
            "learner",
            "text",
            "",
            "the learner that adapted the robot: thompson, pgrl, fixed or random",
            lambda c: c.learner,
        ),
        Column(
            "clock",
            "text",
            "",
            "live (the server's clock) or simulated (the client gave the time)",
            lambda c: c.clock,
        ),
        Column(
            "status",
            "text",
            "",
            "created, running, paused, finished or aborted, when exported",
            lambda c: c.status,
        ),
        Column(
            "ended_by",
            "text",
            "",
            "finished (the session length was reached), stopped (by the clinician) or aborted; "
            "empty if it has not ended",
            lambda c: c.ended_by,
        ),
        Column(
            "end_reason",
            "text",
            "",
            "why it ended, if the server wrote it; a clinician's own words are withheld",
            lambda c: shareable_reason(c.end_reason),
        ),
        Column(
            "created_at",
            "timestamp",
            "UTC",
            "when the session was created (ISO 8601)",
            lambda c: c.created_at,
        ),
        Column(
            "started_at",
            "timestamp",
            "UTC",
            "session clock time of the start (ISO 8601)",
            lambda c: c.started_at,
        ),
        Column(
            "ended_at",
            "timestamp",
            "UTC",
            "session clock time of the end (ISO 8601)",
            lambda c: c.ended_at,
        ),
        Column(
            "active_s",
            "number",
            "s",
            "session time reached: seconds of running, pauses left out",
            lambda c: c.active_seconds,
        ),
        Column("paused_s", "number", "s", "seconds spent paused", lambda c: c.paused_seconds),
        Column(
            "session_length_s",
            "number",
            "s",
            "the session length set: it finishes by itself at this session time",
            lambda c: c.session_seconds,
        ),
        Column(
            "window_s",
            "number",
            "s",
            "the nominal adaptation window: one reward per window",
            lambda c: c.settings["window_seconds"],
        ),
        Column(
            "gate",
            "text",
            "",
            "the adaptation gate: auto, fixed or off",
            lambda c: c.settings.get("gate"),
        ),
        Column(
            "gate_threshold_per_min",
            "number",
            "exercises/min",
            "a fixed gate's threshold; empty for auto and off",
            lambda c: c.settings.get("threshold"),
        ),
        Column(
            "seed",
            "integer",
            "",
            "the learner's random seed (same seed and exercises give the same session)",
            lambda c: c.settings.get("seed"),
        ),
        Column(
            "exercise_total",
            "integer",
            "exercises",
            "exercises counted in the session",
            lambda c: c.exercise_total,
        ),
        Column(
            "exercises_per_min",
            "number",
            "exercises/min",
            "exercise_total divided by active_s in minutes; empty if the session never ran",
            lambda c: c.per_minute,
        ),
        Column(
            "windows",
            "integer",
            "windows",
            "adaptation windows that closed (rows of windows.csv)",
            lambda c: len(c.windows),
        ),
        Column(
            "exercises_in_open_window",
            "integer",
            "exercises",
            "exercises counted in a window that never closed (an aborted or still running "
            "session); exercise_total = the windows' sum + this + exercises_counted_late",
            lambda c: c.exercises_in_open_window,
        ),
        Column(
            "exercises_counted_late",
            "integer",
            "exercises",
            "exercises the scale held that a clinician counted after the session ended "
            "(exercise_counted_late entries): in exercise_total, in no window and not in "
            "learning",
            lambda c: c.exercises_counted_late,
        ),
        Column(
            "intake_instrument",
            "text",
            "",
            "the personality instrument: epi, ipip-big5-extraversion-10 or mini-ipip-extraversion",
            intake("instrument"),
        ),
        Column("intake_version", "text", "", "the instrument's version", intake("version")),
        Column(
            "intake_extraversion",
            "number",
            "score points",
            "the extraversion score (EPI E 0-24; IPIP scale sum)",
            intake("extraversion"),
        ),
        Column(
            "intake_threshold",
            "number",
            "score points",
            "the extraversion score from which the patient counts as an extrovert",
            intake("threshold"),
        ),
        Column(
            "intake_personality",
            "text",
            "",
            "extrovert or introvert, from the intake",
            intake("personality"),
        ),
        Column(
            "intake_flags",
            "text",
            "",
            "quality flags of the intake (codes, separated by ';'), e.g. lie_scale_high",
            lambda c: ";".join(f["code"] for f in c.intake.get("flags") or []),
        ),
        *_behaviour_columns(
            parameters,
            "the behaviour the robot settled on (its last closed window's)",
            lambda c: c.settled_levels(),
            "settled_",
        ),
        *_behaviour_columns(
            parameters,
            "the patient's stated preference in the survey; empty without a survey",
            _stated,
            "stated_",
        ),
    ]


def window_columns(parameters: list[Parameter]) -> list[Column]:
    def w(attribute: str) -> Callable[..., Any]:
        return lambda c, window: getattr(window, attribute)

    return [
        Column(
            "session_id",
            "integer",
            "",
            "the session's id on the exporting server",
            lambda c, w: c.session_id,
        ),
        Column(
            "patient_code",
            "text",
            "",
            "the clinic's pseudonymous patient code",
            lambda c, w: c.patient_code,
        ),
        Column("window", "integer", "", "the window's index in the session, from 0", w("index")),
        Column(
            "start_s",
            "number",
            "s",
            "session time at which the window opened (pauses left out)",
            w("start"),
        ),
        Column("end_s", "number", "s", "session time at which it closed", w("end")),
        Column(
            "duration_s",
            "number",
            "s",
            "end_s - start_s; shorter than the nominal window only for the last window of a "
            "stopped session",
            lambda c, w: w.end - w.start,
        ),
        Column(
            "started_at",
            "timestamp",
            "UTC",
            "clock time the window opened (ISO 8601)",
            w("started_at"),
        ),
        Column(
            "ended_at",
            "timestamp",
            "UTC",
            "clock time it closed (ISO 8601); a pause inside the window makes it later",
            w("ended_at"),
        ),
        *_behaviour_columns(
            parameters, "the behaviour the window ended with", lambda c, w: w.behaviour
        ),
        Column(
            "trial",
            "boolean",
            "",
            "true: the learner was trying this behaviour; false: the robot held its behaviour (the"
            " gate held, or a clinician decided)",
            w("trial"),
        ),
        Column(
            "exercises", "integer", "exercises", "exercises counted in the window", w("exercises")
        ),
        Column(
            "rate_per_min", "number", "exercises/min", "exercises / (duration_s / 60)", w("rate")
        ),
        Column(
            "adjusted_rate_per_min",
            "number",
            "exercises/min",
            "equal to rate_per_min since rewards are counted, not compensated (sessions "
            "recorded before then: scaled back to the session's start for fatigue)",
            w("adjusted_rate"),
        ),
        Column(
            "reward",
            "number",
            "exercises",
            "what the learner was told: the counted rate times the nominal window (a full "
            "window's count; at most twice the count of a window cut short)",
            w("reward"),
        ),
        Column(
            "told",
            "boolean",
            "",
            "whether the learner learnt from the window (not if a clinician decided it or it "
            "lasted less than half a window)",
            w("told"),
        ),
        Column(
            "adapting",
            "boolean",
            "",
            "whether the gate let the learner adapt after this window",
            w("adapting"),
        ),
        Column(
            "gate_threshold_per_min",
            "number",
            "exercises/min",
            "the gate's threshold after this window; empty while the auto gate is still learning "
            "the patient's best",
            w("threshold"),
        ),
    ]


FLAT = {
    "active_seconds",
    "window",
    "index",
    "count",
    "exercise_total",
    "weight_grams",
    "occurred_at",
    "trial",
    "reason",
    "behaviour",
    "parameters",
    "preferred",
}


def _event_levels(content: SessionContent, event: dict[str, Any]) -> dict[str, Any] | None:
    data = event["data"]
    levels = data.get("behaviour") or data.get("parameters") or data.get("preferred")
    if isinstance(levels, list) and len(levels) == len(content.space.names):
        levels = dict(zip(content.space.names, levels, strict=True))
    return levels if isinstance(levels, dict) else None


def _event_active(content: SessionContent, event: dict[str, Any], clock: SessionClock) -> Any:
    if "active_seconds" in event["data"]:
        return event["data"]["active_seconds"]
    return clock.active_at(datetime.fromisoformat(event["at"]))


def event_columns(parameters: list[Parameter]) -> list[Column]:
    def data(key: str) -> Callable[..., Any]:
        return lambda c, e, clock: e["data"].get(key)

    return [
        Column(
            "session_id",
            "integer",
            "",
            "the session's id on the exporting server",
            lambda c, e, k: c.session_id,
        ),
        Column(
            "patient_code",
            "text",
            "",
            "the clinic's pseudonymous patient code",
            lambda c, e, k: c.patient_code,
        ),
        Column(
            "seq",
            "integer",
            "",
            "the entry's number in the session's log, from 1",
            lambda c, e, k: e["seq"],
        ),
        Column(
            "type",
            "text",
            "",
            "what happened: created, started, exercise_counted, clock, paused, resumed, "
            "behaviour_changed, window_closed, learner_iteration, adaptation_gated, "
            "clinician_override, override_cleared, learning_frozen, learning_unfrozen, note, "
            "survey, scale_health, stopped, finished, aborted (docs/server.md, 'The event log')",
            lambda c, e, k: e["type"],
        ),
        Column(
            "at",
            "timestamp",
            "UTC",
            "session clock time of the entry (ISO 8601)",
            lambda c, e, k: e["at"],
        ),
        Column(
            "active_s",
            "number",
            "s",
            "session time of the entry (pauses left out); empty before the start",
            lambda c, e, k: _event_active(c, e, k),
        ),
        Column(
            "window",
            "integer",
            "",
            "the window the entry belongs to (exercise_counted, window_closed, learner_iteration)",
            lambda c, e, k: e["data"].get("window", e["data"].get("index")),
        ),
        Column(
            "count",
            "integer",
            "exercises",
            "exercise_counted: exercises in this scale event",
            data("count"),
        ),
        Column(
            "exercise_total",
            "integer",
            "exercises",
            "exercise_counted: the session's total after it",
            data("exercise_total"),
        ),
        Column(
            "weight_grams",
            "number",
            "g",
            "exercise_counted: the scale's stable reading",
            data("weight_grams"),
        ),
        Column(
            "occurred_at",
            "timestamp",
            "UTC",
            "exercise_counted: when the scale counted it, as it reported (ISO 8601)",
            data("occurred_at"),
        ),
        Column(
            "trial",
            "boolean",
            "",
            "behaviour_changed, window_closed: whether it is a learner's trial",
            data("trial"),
        ),
        Column(
            "reason",
            "text",
            "",
            "behaviour_changed: why (start, trial, holding, override, frozen); finished, stopped, "
            "aborted: why it ended (a clinician's own words are withheld)",
            lambda c, e, k: shareable(e["type"], e["data"]).get("reason"),
        ),
        *_behaviour_columns(
            parameters,
            "the levels the entry names: the new behaviour (behaviour_changed), the window's "
            "(window_closed, learner_iteration), those set by hand (clinician_override), the "
            "stated preference (survey)",
            lambda c, e, k: _event_levels(c, e),
        ),
        Column(
            "data_json",
            "json",
            "",
            "the entry's other fields as JSON, see docs/server.md; a note's text, a clinician's"
            " own reasons and who decided a held event are withheld",
            lambda c, e, k: {
                key: v for key, v in shareable(e["type"], e["data"]).items() if key not in FLAT
            },
        ),
    ]


def _write(columns: list[Column], rows: Iterable[tuple[Any, ...]]) -> str:
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow([c.name for c in columns])
    for args in rows:
        writer.writerow([_cell(c.value(*args)) for c in columns])
    return out.getvalue()


def data_dictionary(tables: dict[str, list[Column]]) -> str:
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(["file", "column", "type", "unit", "description"])
    for file, columns in tables.items():
        for c in columns:
            writer.writerow([_cell(v) for v in (file, c.name, c.type, c.unit, c.description)])
    writer.writerow(
        [
            "(all)",
            "",
            "",
            "",
            "UTF-8, comma-separated, one header row; an empty cell is a missing value; "
            "booleans are true/false; timestamps ISO 8601 in UTC; session time in seconds "
            "with pauses left out; a text cell that would start with = + - @, a tab or a "
            "carriage return starts with a single quote instead, so that no spreadsheet runs it "
            "as a formula (remove the quote to get the text as entered)",
        ]
    )
    return out.getvalue()


def tables(contents: list[SessionContent]) -> dict[str, str]:
    """The CSV files for these sessions, by file name."""
    parameters = known_parameters(p for c in contents for p in c.space.parameters)
    sessions, windows, events = (
        session_columns(parameters),
        window_columns(parameters),
        event_columns(parameters),
    )
    window_rows: list[tuple[SessionContent, Window]] = [(c, w) for c in contents for w in c.windows]
    event_rows = []
    for c in contents:
        clock = SessionClock.of(c.entries, c.session_seconds)
        event_rows += [(c, e, clock) for e in c.document["events"]]
    return {
        "sessions.csv": _write(sessions, ((c,) for c in contents)),
        "windows.csv": _write(windows, window_rows),
        "events.csv": _write(events, event_rows),
        "data_dictionary.csv": data_dictionary(
            {"sessions.csv": sessions, "windows.csv": windows, "events.csv": events}
        ),
    }


def zip_tables(files: dict[str, str], *, exported_at: datetime) -> bytes:
    buffer = io.BytesIO()
    stamp = exported_at.timetuple()[:6]
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name in FILES:
            info = zipfile.ZipInfo(name, date_time=stamp)
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, files[name].encode("utf-8"))
    return buffer.getvalue()


def session_zip(content: SessionContent, *, exported_at: datetime) -> bytes:
    return zip_tables(tables([content]), exported_at=exported_at)


class _Pieces(io.RawIOBase):
    """Where a zip being streamed is written: the bytes so far, taken away as they are sent."""

    def __init__(self) -> None:
        self._parts: list[bytes] = []

    def writable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        self._parts.append(bytes(data))
        return len(data)

    def take(self) -> bytes:
        data = b"".join(self._parts)
        self._parts.clear()
        return data


def _entry(name: str, stamp: tuple[int, ...]) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=stamp)  # type: ignore[arg-type]
    info.compress_type = zipfile.ZIP_DEFLATED
    return info


def study_zip(
    contents: Iterable[SessionContent], parameters: list[Parameter], *, exported_at: datetime
) -> Iterator[bytes]:
    """A study's zip in pieces, one session in memory at a time; ``parameters``: all of theirs."""
    sessions, windows, events = (
        session_columns(parameters),
        window_columns(parameters),
        event_columns(parameters),
    )
    stamp = exported_at.timetuple()[:6]
    out = _Pieces()
    # Windows and events wait in files on disk while sessions.csv streams out.
    with (
        tempfile.TemporaryFile("w+", encoding="utf-8", newline="") as window_file,
        tempfile.TemporaryFile("w+", encoding="utf-8", newline="") as event_file,
        zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive,
    ):
        window_rows, event_rows = csv.writer(window_file), csv.writer(event_file)
        window_rows.writerow([c.name for c in windows])
        event_rows.writerow([c.name for c in events])
        with archive.open(_entry("sessions.csv", stamp), "w") as entry:
            text = io.TextIOWrapper(entry, encoding="utf-8", newline="")
            session_rows = csv.writer(text)
            session_rows.writerow([c.name for c in sessions])
            for content in contents:
                session_rows.writerow([_cell(c.value(content)) for c in sessions])
                for window in content.windows:
                    window_rows.writerow([_cell(c.value(content, window)) for c in windows])
                clock = SessionClock.of(content.entries, content.session_seconds)
                for event in content.document["events"]:
                    event_rows.writerow([_cell(c.value(content, event, clock)) for c in events])
                text.flush()
                yield out.take()
            text.flush()
            text.detach()
        for name, file in (("windows.csv", window_file), ("events.csv", event_file)):
            file.seek(0)
            # Sizes are known only at the end: ZIP64, so a study's events may pass 2 GiB.
            with archive.open(_entry(name, stamp), "w", force_zip64=True) as entry:
                while chunk := file.read(1 << 16):
                    entry.write(chunk.encode("utf-8"))
                    yield out.take()
        archive.writestr(
            _entry("data_dictionary.csv", stamp),
            data_dictionary(
                {"sessions.csv": sessions, "windows.csv": windows, "events.csv": events}
            ).encode("utf-8"),
        )
    yield out.take()

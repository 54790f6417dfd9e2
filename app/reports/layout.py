"""The readable session report as a list of blocks, which the PDF and HTML renderers draw.

Both formats show the same words and numbers because both walk these blocks.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import TYPE_CHECKING, Any

from app.reports.content import SessionContent
from app.reports.filing import Filing
from app.sessions.prior import describe_prior, prior_of

if TYPE_CHECKING:  # matplotlib is imported when a report is drawn, not when the server starts
    from app.reports.charts import Chart

EM_DASH = "\u2014"
EN_DASH = "\u2013"


@dataclass(frozen=True)
class Heading:
    text: str
    part: bool = False  # opens a part of the report (the appendix), above its sections


@dataclass(frozen=True)
class Paragraph:
    text: str
    kind: str = "body"  # "body", "lead", "small", "warning"


@dataclass(frozen=True)
class Facts:
    """Label: value rows."""

    rows: list[tuple[str, str]]


@dataclass(frozen=True)
class Table:
    header: list[str]
    rows: list[list[str]]
    numeric: tuple[int, ...] = ()  # columns aligned right
    widths: tuple[float, ...] | None = None  # relative column widths; None: even


@dataclass(frozen=True)
class Figure:
    chart: Chart


@dataclass(frozen=True)
class Signature:
    """Lines to sign on by hand, each with what goes on it written below."""

    lines: tuple[str, ...]


@dataclass(frozen=True)
class PageBreak:
    pass


Block = Heading | Paragraph | Facts | Table | Figure | Signature | PageBreak


# --- words for numbers and times ---------------------------------------------------------


def clock(seconds: float | None) -> str:
    """Session time as m:ss (h:mm:ss past an hour)."""
    if seconds is None:
        return "before the start"
    total = round(seconds)
    hours, rest = divmod(total, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


# Times are on the clinic's clock (Filing.zone), labelled with its zone's name.


def day(at: datetime | None, filing: Filing) -> str:
    if at is None:
        return EM_DASH
    local = filing.local(at)
    return f"{local:%A} {local.day} {local:%B %Y}"


def time_of_day(at: datetime | None, filing: Filing) -> str:
    """The clock time without its zone: for a column whose header names the zone."""
    return EM_DASH if at is None else f"{filing.local(at):%H:%M:%S}"


def stamp(at: datetime | None, filing: Filing) -> str:
    return EM_DASH if at is None else f"{filing.local(at):%Y-%m-%d %H:%M} ({filing.zone_name})"


def number(value: float | None, digits: int = 1) -> str:
    return EM_DASH if value is None else f"{value:.{digits}f}"


def _levels(content: SessionContent, behaviour: dict[str, Any]) -> str:
    return " \u00b7 ".join(content.label(name, value) for name, value in behaviour.items())


def settled_words(content: SessionContent) -> str:
    settled = content.settled()
    if settled is None:
        return "nothing: the session never started"
    words = " \u00b7 ".join(d["label"] for d in settled)
    running = content.segments[-1]["behaviour"] if content.segments else None
    if content.ended_by == "aborted" and running and running != content.settled_levels():
        # The abort left a window open: what ran in it was never judged.
        words += (
            f" (the last closed window's; it was running {_levels(content, running)} when aborted)"
        )
    return words


def status_words(content: SessionContent) -> str:
    if content.ended_by == "finished":
        return f"finished: the session length ({clock(content.session_seconds)}) was reached"
    if content.ended_by == "stopped":
        return f"stopped by the clinician at {clock(content.active_seconds)}"
    if content.ended_by == "aborted":
        if not content.ran:
            return "aborted before it started"
        return f"aborted at {clock(content.active_seconds)} (does not count as finished)"
    if content.status == "created":
        return "created, not started"
    return f"{content.status} (still going when exported, at {clock(content.active_seconds)})"


def _scores(intake: dict[str, Any]) -> str:
    return ", ".join(f"{key} {value}" for key, value in intake["scores"].items())


def settings_words(content: SessionContent) -> list[tuple[str, str]]:
    s = content.settings
    gate = {
        "auto": f"auto (holds at {s.get('gate_fraction', 0.9):g} of the patient's own best rate)",
        "fixed": f"fixed (holds at {s.get('threshold')} exercises/min)",
        "off": "off (always adapting)",
    }.get(s.get("gate"), str(s.get("gate")))
    rows = [
        ("Session length", f"{s['session_minutes']:g} min"),
        ("Window", f"{s['window_seconds']:g} s (one reward per window)"),
        ("Gate", gate),
    ]
    for option in ("perturbations", "eta", "gentle"):
        if s.get(option) is not None:
            rows.append((option.capitalize(), str(s[option])))
    start = content.document["state"]["engine"]["learner"]["start"]
    rows.append(
        ("Starting behaviour", _levels(content, dict(zip(content.space.names, start, strict=True))))
    )
    rows.append(("Learner started from", describe_prior(prior_of(s))))
    rows.append(("Seed", f"{s['seed']} (reproduces the learner's choices)"))
    rows.append(("Clock", "live (the server's)" if content.clock == "live" else "simulated"))
    return rows


# --- the report ---------------------------------------------------------------------------


def numbers_blocks(content: SessionContent, filing: Filing) -> list[Block]:
    per_window = content.per_window()
    stated = (content.survey or {}).get("preferred")
    rows = [
        ("Patient", content.patient_code),
        ("Date", day(content.started_at or content.created_at, filing)),
        ("Status", status_words(content)),
        (
            "Session time",
            f"{clock(content.active_seconds)}"
            + (f" (plus {clock(content.paused_seconds)} paused)" if content.paused_seconds else ""),
        ),
        *(
            [("Behaviours", pose_words(content))]
            if content.scored_by_pose
            else [
                ("Exercises in total", str(content.exercise_total)),
                ("Exercises per minute", number(content.per_minute)),
                (
                    "Adaptation windows",
                    f"{len(content.windows)}"
                    + (
                        f" (mean {per_window['mean']:.1f}, fewest {per_window['min']:g}, "
                        f"most {per_window['max']:g} exercises per window)"
                        if per_window
                        else ""
                    ),
                ),
            ]
        ),
        ("Robot settled on", settled_words(content)),
        (
            "Patient said they preferred",
            _levels(content, stated) if stated else "no survey recorded",
        ),
    ]
    if content.exercises_in_open_window:
        rows.append(
            (
                "Not in any window",
                f"{content.exercises_in_open_window} exercises of a window that never closed",
            )
        )
    if content.exercises_counted_late:
        rows.append(
            (
                "Counted after the end",
                f"{content.exercises_counted_late} exercises the scale held, counted by a "
                "clinician once the session had ended (in the total, not in learning)",
            )
        )
    overrides = sum(1 for m in content.marks if m.type == "clinician_override")
    notes = sum(1 for m in content.marks if m.type == "note")
    rows.append(
        (
            "Clinician",
            f"{overrides} override{'' if overrides == 1 else 's'}, "
            f"{notes} note{'' if notes == 1 else 's'}",
        )
    )
    return [Heading("In numbers"), Facts(rows)]


def pose_words(content: SessionContent) -> str:
    """How many behaviours motion capture scored, and their mean reward."""
    told, mean = content.pose_scores()
    scored = f"{told} of {len(content.windows)} scored from motion capture"
    return scored + ("" if mean is None else f" (mean reward {mean:.0f})")


def intake_blocks(content: SessionContent, filing: Filing) -> list[Block]:
    intake = content.intake
    flags = intake.get("flags") or []
    rows = [
        (
            "Instrument",
            f"{content.instrument_title} ({intake['instrument']}, version {intake['version']})",
        ),
        ("Scores", _scores(intake)),
        (
            "Extraversion",
            f"{intake['extraversion']:g} (extrovert from {intake['threshold']:g})",
        ),
        ("Class", intake["personality"]),
        ("Flags", "; ".join(f["message"] for f in flags) if flags else "none"),
        ("Recorded", stamp(datetime.fromisoformat(intake["created_at"]), filing)),
    ]
    return [Heading("Intake"), Facts(rows)]


def session_blocks(content: SessionContent, filing: Filing) -> list[Block]:
    rows = [
        ("Protocol", f"{content.protocol_title} ({content.protocol})"),
        ("Learner", f"{content.learner}: {content.learner_line}"),
        ("Parameter set", content.personality),
        *settings_words(content),
        ("Started", stamp(content.started_at, filing)),
        ("Ended", stamp(content.ended_at, filing)),
    ]
    return [Heading("Session settings"), Facts(rows)]


def learned_blocks(content: SessionContent) -> list[Block]:
    blocks: list[Block] = [Heading("What the robot learned")]
    settled = content.settled()
    if settled is None:
        blocks.append(Paragraph("The session never started: the robot ran no behaviour."))
        return blocks
    blocks.append(
        Paragraph(
            "The behaviour the robot settled on is the one of its last closed window. The "
            "survey, if recorded, is what the patient said after the session."
        )
    )
    learned = content.preferred_by_learner()
    preference = content.preference()
    header = ["Parameter", "Robot settled on", "Patient said"]
    if learned is not None:
        header.append("Learner thinks best (probability)")
    header.append("Agree")
    rows = []
    for row in content.survey_against_learned():
        name = row["parameter"]
        cells = [
            row["title"],
            content.label(name, row["settled"]),
            EM_DASH if row["stated"] is None else content.label(name, row["stated"]),
        ]
        if learned is not None and preference is not None:
            level = learned[name]
            cells.append(f"{content.label(name, level)} ({preference[name][level - 1]:.0%})")
        cells.append(EM_DASH if row["agrees"] is None else ("yes" if row["agrees"] else "no"))
        rows.append(cells)
    blocks.append(Table(header, rows))
    if content.learned is not None:
        blocks += learned_against_preferred(content)
    blocks.append(
        Paragraph(
            "Agree: whether the robot settled on the level the patient said they preferred."
            + (
                " Learner thinks best: the level Thompson sampling's final estimate makes most "
                "probably the one the patient does best with, and that probability; every "
                "level's below."
                if preference is not None
                else ""
            ),
            "small",
        )
    )
    if preference is not None:
        blocks.append(
            Table(
                ["Parameter", "Probability per level"],
                [
                    [
                        content.parameter(name).title,
                        ", ".join(
                            f"{content.label(name, i + 1)} {p:.0%}" for i, p in enumerate(probs)
                        ),
                    ]
                    for name, probs in preference.items()
                ],
                widths=(1, 2.6),
            )
        )
    ratings = (content.survey or {}).get("ratings") or {}
    if ratings:
        blocks.append(
            Table(
                ["The patient rated the robot as ...", "Rating (1-7)"],
                [[item, str(value)] for item, value in ratings.items()],
                numeric=(1,),
                widths=(3, 1),
            )
        )
        blocks.append(
            Paragraph("Ratings: 1 strongly disagree, 4 neither, 7 strongly agree.", "small")
        )
    return blocks


def learned_against_preferred(content: SessionContent) -> list[Block]:
    """Mitsunaga 2008 Table II and Fig. 4-5: the learned value (mean of the last quarter)
    against what the patient said they preferred and found acceptable."""
    rows = []
    for row in content.survey_against_learned():
        if "learned" not in row:
            continue
        parameter = content.parameter(row["parameter"])
        band = row["acceptable"]
        rows.append(
            [
                row["title"],
                parameter.format(row["learned"]),
                EM_DASH if row["stated"] is None else parameter.format(row["stated"]),
                EM_DASH
                if band is None
                else f"{parameter.format(band[0])} {EN_DASH} {parameter.format(band[1])}",
                EM_DASH if row["within"] is None else ("yes" if row["within"] else "no"),
            ]
        )
    return [
        Table(["Parameter", "Learned", "Patient said", "Acceptable to them", "Within"], rows),
        Paragraph(
            "Learned: each parameter's mean over the last quarter of the session (Mitsunaga "
            "2008 Table II). Within: whether it lies in the interval the patient said was "
            "acceptable (Fig. 4-5).",
            "small",
        ),
    ]


def charts_blocks(content: SessionContent, drawn: list[Chart]) -> list[Block]:
    blocks: list[Block] = []
    for chart in drawn:
        blocks += [Heading(chart.title), Figure(chart), Paragraph(chart.caption, "small")]
    return blocks


def pose_windows_blocks(content: SessionContent) -> list[Block]:
    """Each behaviour's body signals and reward (Mitsunaga 2008 Sec. II-B)."""
    rows = [
        [
            str(w.index + 1),
            f"{clock(w.start)}\u2013{clock(w.end)}",
            _levels(content, w.behaviour),
            window_kind(content, w),
            EM_DASH if w.movement_mm is None else f"{w.movement_mm:.0f}",
            EM_DASH if w.gaze_fraction is None else f"{w.gaze_fraction:.0%}",
            f"{w.reward:.0f}",
            "yes" if w.told else "no",
        ]
        for w in content.windows
    ]
    return [
        Heading("Body signals per behaviour"),
        Table(
            ["#", "Session time", "Behaviour", "Kind", "Moved (mm)", "Gaze", "Reward", "Learnt"],
            rows,
            numeric=(0, 4, 5, 6),
            widths=(0.8, 2.2, 5.2, 1.7, 1.8, 1.5, 1.5, 1.2),
        ),
        Paragraph(
            "Moved: how far the patient's head moved in the behaviour; gaze: the share of it "
            "they looked at the robot (within 10 degrees). Reward: -0.2 x moved + 500 x gaze "
            "(Mitsunaga 2008). Learnt: whether the learner learnt from it (not from behaviours "
            "a clinician decided or with too few motion-capture frames).",
            "small",
        ),
    ]


def windows_blocks(content: SessionContent) -> list[Block]:
    if content.scored_by_pose and content.windows:
        return pose_windows_blocks(content)
    blocks: list[Block] = [Heading("Exercises per window")]
    if not content.windows:
        blocks.append(Paragraph("No adaptation window closed in this session."))
        return blocks
    rows = [
        [
            str(w.index + 1),
            f"{clock(w.start)}\u2013{clock(w.end)}",
            _levels(content, w.behaviour),
            window_kind(content, w),
            str(w.exercises),
            f"{w.rate:.1f}",
            f"{w.reward:.1f}",
            "yes" if w.told else "no",
        ]
        for w in content.windows
    ]
    blocks.append(
        Table(
            ["#", "Session time", "Behaviour", "Kind", "Exercises", "Per min", "Reward", "Learnt"],
            rows,
            numeric=(0, 4, 5, 6),
            widths=(0.8, 2.2, 5.2, 1.7, 1.8, 1.5, 1.5, 1.2),
        )
    )
    blocks.append(
        Paragraph(
            "Kind: trial, a behaviour the learner tried; held, it kept the last one; "
            "clinician, a clinician decided (an override, or learning frozen). "
            "Reward: the exercises a full window would have held, corrected for fatigue. "
            "Learnt: whether the learner learnt from the window (not from windows a "
            "clinician decided or that were cut to less than half their length).",
            "small",
        )
    )
    return blocks


def window_kind(content: SessionContent, window: Any) -> str:
    """trial, held (the learner kept its behaviour) or clinician (a clinician decided)."""
    if window.trial:
        return "trial"
    # Every window long enough is learnt from, unless a clinician decided it (Engine).
    long_enough = window.end - window.start >= 0.5 * content.settings["window_seconds"]
    return "clinician" if long_enough and not window.told else "held"


def _mark_words(content: SessionContent, type: str, data: dict[str, Any]) -> str:
    if type == "clinician_override":
        return "Override: " + _levels(content, data["parameters"])
    if type == "override_cleared":
        return "Override ended: the learner decides again"
    if type == "learning_frozen":
        return "Learning frozen: the robot holds its behaviour"
    if type == "learning_unfrozen":
        return "Learning unfrozen"
    if type == "paused":
        return "Paused"
    if type == "resumed":
        return "Resumed"
    if type == "note":
        return f"Note: {data.get('text', '')}"
    return type


def marks_blocks(content: SessionContent, filing: Filing) -> list[Block]:
    blocks: list[Block] = [Heading("Clinician overrides, pauses and notes")]
    if not content.marks:
        blocks.append(
            Paragraph("None: the robot adapted on its own throughout and no note was added.")
        )
        return blocks
    blocks.append(
        Table(
            ["Session time", f"Clock time ({filing.zone_name})", "What"],
            [
                [
                    clock(m.active_seconds),
                    time_of_day(m.at, filing),
                    _mark_words(content, m.type, m.data),
                ]
                for m in content.marks
            ],
            widths=(2.2, 2.8, 10),
        )
    )
    return blocks

"""The report's first page: a clinical summary in a clinician's words, to sign and file.

Who, when, what was done, what suited the patient and what to try next session; the
engine's detail (learner, seed, rewards) is left to the appendix.
"""

from __future__ import annotations

from typing import Any

from app.reports.content import SessionContent
from app.reports.filing import Filing
from app.reports.layout import (
    EM_DASH,
    Block,
    Facts,
    Heading,
    Paragraph,
    Signature,
    clock,
    day,
    number,
    pose_words,
    status_words,
)
from app.sessions.prior import carries_prior


def _behaviour(content: SessionContent, behaviour: dict[str, Any]) -> str:
    """A behaviour as a clinician reads it: 'Therapy style: Supportive; Robot speed: 0.1 m/s'."""
    return "; ".join(
        f"{content.parameter(name).title}: {content.label(name, value)}"
        for name, value in behaviour.items()
    )


def _who(content: SessionContent, filing: Filing) -> list[tuple[str, str]]:
    born = f", born {content.birth_year}" if content.birth_year else ""
    rows = [
        ("Patient", f"{content.patient_code}{born}"),
        ("Clinician", filing.clinician or EM_DASH),
    ]
    if filing.site:
        rows.append(("Site", filing.site))
    return rows


def _when(content: SessionContent, filing: Filing) -> list[tuple[str, str]]:
    began = content.started_at or content.created_at
    if content.started_at is None:
        hours = f"not started (created {filing.local(began):%H:%M})"
    else:
        began_at = f"{filing.local(content.started_at):%H:%M}"
        ended_at = f"{filing.local(content.ended_at):%H:%M}" if content.ended_at else None
        # A session within one minute shows one time, not "10:00-10:00".
        hours = began_at if ended_at in (None, began_at) else f"{began_at}\u2013{ended_at}"
    return [("Date", day(began, filing)), ("Time", f"{hours} ({filing.zone_name})")]


def _done(content: SessionContent) -> list[tuple[str, str]]:
    paused = f" (plus {clock(content.paused_seconds)} paused)" if content.paused_seconds else ""
    rate = f" ({number(content.per_minute)} a minute)" if content.per_minute is not None else ""
    spent = f"{clock(content.active_seconds)} of {clock(content.session_seconds)} planned{paused}"
    rows = [
        ("Therapy", content.protocol_title),
        *(
            [("Session time", spent), ("Behaviours", pose_words(content))]
            if content.scored_by_pose
            else [("Time exercising", spent), ("Exercises", f"{content.exercise_total}{rate}")]
        ),
        ("How it ended", status_words(content)),
    ]
    if content.ended_by in ("stopped", "aborted"):
        rows.append(("Reason given", content.end_reason or "none given"))
    hand = sum(1 for m in content.marks if m.type == "clinician_override")
    if hand:
        times = "once" if hand == 1 else f"{hand} times"
        rows.append(("Behaviour set by hand", f"{times} (see overrides, pauses and notes)"))
    return rows


def best_window(content: SessionContent) -> tuple[dict[str, Any], float] | None:
    """The behaviour with which the patient did most exercises a minute, and that rate."""
    rates: dict[tuple, list[float]] = {}
    for window in content.windows:
        rates.setdefault(tuple(window.behaviour.items()), []).append(window.rate)
    if not rates:
        return None
    key, values = max(rates.items(), key=lambda item: sum(item[1]) / len(item[1]))
    return dict(key), sum(values) / len(values)


def suited(content: SessionContent) -> list[str]:
    """What suited the patient, in sentences."""
    settled = content.settled_levels()
    if settled is None:
        return ["The session did not start, so the robot tried nothing with the patient."]
    if content.learned is not None:
        return said_of_learned(content)
    said = [f"By the end the robot worked with: {_behaviour(content, settled)}."]
    best = best_window(content)
    if best is not None and best[1] > 0:
        said.append(
            f"The patient exercised most ({best[1]:.1f} a minute) with: "
            f"{_behaviour(content, best[0])}."
        )
    stated = (content.survey or {}).get("preferred")
    if not stated:
        said.append("The patient was not asked afterwards which behaviour they preferred.")
        return said
    said.append(f"Afterwards the patient said they preferred: {_behaviour(content, stated)}.")
    rows = [r for r in content.survey_against_learned() if r["agrees"] is not None]
    same = [r["title"].lower() for r in rows if r["agrees"]]
    differ = [r["title"].lower() for r in rows if not r["agrees"]]
    if not differ:
        said.append("That is what the robot settled on.")
    elif same:
        said.append(f"That matches the robot for {_and(same)}, but not for {_and(differ)}.")
    else:
        said.append("The robot settled on something else for each of them.")
    return said


def said_of_learned(content: SessionContent) -> list[str]:
    """What suited the patient of a continuous protocol: what the robot learned (the mean of
    the last quarter, Mitsunaga 2008 Table II) against what they found acceptable."""
    assert content.learned is not None
    said = [f"Over the last quarter the robot worked with: {_behaviour(content, content.learned)}."]
    stated = (content.survey or {}).get("preferred")
    if not stated:
        said.append("The patient was not asked afterwards which values they preferred.")
        return said
    said.append(f"Afterwards the patient said they preferred: {_behaviour(content, stated)}.")
    rows = [r for r in content.survey_against_learned() if r.get("within") is not None]
    inside = [r["title"].lower() for r in rows if r["within"]]
    outside = [r["title"].lower() for r in rows if not r["within"]]
    if not rows:
        said.append("They gave no acceptable range, so the learned values are not judged.")
    elif not outside:
        said.append("Every learned value lies within what they said was acceptable.")
    elif inside:
        said.append(
            f"What the robot learned is within what they found acceptable for {_and(inside)}, "
            f"but not for {_and(outside)}."
        )
    else:
        said.append("None of the learned values is within what they found acceptable.")
    return said


def next_time(content: SessionContent) -> list[str]:
    """What to try next session, from this one's facts: a suggestion the clinician weighs."""
    if not content.ran:
        return ["Run the session: nothing was learnt from this one."]
    said = []
    if content.ended_by in ("stopped", "aborted") and (
        content.active_seconds < content.session_seconds
    ):
        said.append(
            f"This session ended early ({clock(content.active_seconds)} of "
            f"{clock(content.session_seconds)}): repeat it before drawing conclusions."
        )
    rows = content.survey_against_learned()
    differ = [r for r in rows if r["agrees"] is False]
    outside = [r for r in rows if r.get("within") is False]
    if content.survey and any(r.get("within") is not None for r in rows):
        # A continuous protocol with acceptable ranges: judged by range, not by equality.
        said.append(
            "Start from the behaviour the robot settled on"
            + (
                " and watch "
                + _and(
                    [
                        f"{r['title'].lower()} (the robot learned "
                        f"{content.label(r['parameter'], r['learned'])}, acceptable to the "
                        f"patient {content.label(r['parameter'], r['acceptable'][0])} to "
                        f"{content.label(r['parameter'], r['acceptable'][1])})"
                        for r in outside
                    ]
                )
                if outside
                else ": what it learned is acceptable to the patient"
            )
            + "."
        )
    elif not content.survey:
        said.append(
            "Start from the behaviour the robot settled on, and ask the patient the "
            "end-of-session survey so their own preference is on record."
        )
    elif differ:
        said.append(
            "Start from the behaviour the robot settled on and watch "
            + _and(
                [
                    f"{r['title'].lower()} (the patient said "
                    f"{content.label(r['parameter'], r['stated'])}, the robot settled on "
                    f"{content.label(r['parameter'], r['settled'])})"
                    for r in differ
                ]
            )
            + "."
        )
    else:
        said.append("Start from the same behaviour: the robot and the patient agree on it.")
    if content.status == "finished" and carries_prior(content.learner):
        # Only a finished session of a learning learner can be a prior (app/sessions/prior).
        said.append(
            "When you create the next session, the robot can start from this patient's "
            "sessions, so it begins from what it learnt today."
        )
    return said


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def summary_blocks(content: SessionContent, filing: Filing) -> list[Block]:
    """The first page: the facts a clinician files, their words, and a line to sign."""
    notes = [m for m in content.marks if m.type == "note"]
    blocks: list[Block] = [
        Heading("Clinical summary"),
        Facts(_who(content, filing) + _when(content, filing) + _done(content)),
        Heading("What suited the patient"),
        *[Paragraph(text) for text in suited(content)],
        Heading("To try next session"),
        *[Paragraph(text) for text in next_time(content)],
    ]
    if notes:
        blocks += [
            Heading("Notes"),
            *[Paragraph(f"{filing.local(m.at):%H:%M} {m.data.get('text', '')}") for m in notes],
        ]
    blocks += [
        Paragraph(
            f"Times are in the clinic's time zone, {filing.zone_name}. The detail the "
            "robot's learning used is in the appendix.",
            "small",
        ),
        Signature(("Clinician's signature", "Date")),
    ]
    return blocks

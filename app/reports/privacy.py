"""What leaves the clinic in shareable exports (CSV, study export, FHIR): no free text.

Patients have no names in Attune, but clinicians type free text: notes, and the reason a
session was stopped or aborted. That text can name or describe a person, so shareable
exports carry a placeholder instead, as for the username of whoever decided a held event;
the PDF, HTML and JSON, which go to the patient's file, keep them.
"""

from __future__ import annotations

from typing import Any

WITHHELD = "(free text withheld)"
# Reasons the server writes itself; anything else was typed by a clinician.
STANDARD_REASONS = frozenset(
    {"session length reached", "stopped by the clinician", "aborted by the clinician"}
)


def shareable(type: str, data: dict[str, Any]) -> dict[str, Any]:
    """A log entry's data with clinicians' own words and names replaced by a placeholder."""
    if type == "note":
        return {**data, "text": WITHHELD}
    if type in ("stopped", "aborted") and data.get("reason") not in STANDARD_REASONS:
        return {**data, "reason": WITHHELD}
    if type == "held_resolved" and "by" in data:
        return {**data, "by": WITHHELD}
    return data


def shareable_reason(reason: str | None) -> str | None:
    if reason is None or reason in STANDARD_REASONS:
        return reason
    return WITHHELD


def research_document(document: dict[str, Any], pseudonym: str) -> dict[str, Any]:
    """A session's document as a researcher gets it: the patient under ``pseudonym``."""
    # The log as every shareable export gives it; the CSV tables withhold the same again.
    events = [{**e, "data": shareable(e["type"], e["data"] or {})} for e in document["events"]]
    return {**document, "patient": {**document["patient"], "code": pseudonym}, "events": events}

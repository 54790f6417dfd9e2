"""The readable session report in reading order: the clinical summary, the detail, the appendix."""

from __future__ import annotations

from app.reports import layout
from app.reports.clinical import summary_blocks
from app.reports.content import SessionContent
from app.reports.filing import Filing


def report_blocks(
    content: SessionContent, filing: Filing, width_cm: float = 17.0
) -> list[layout.Block]:
    """Page one a clinician files; then the charts and the clinician's actions; then the
    appendix of the engine's detail (learner, seed, windows and rewards) for researchers."""
    from app.reports.charts import charts

    drawn = charts(content, width_cm)
    return [
        layout.Paragraph(
            f"Patient {content.patient_code} \u00b7 session {content.session_id} \u00b7 "
            f"{layout.day(content.started_at or content.created_at, filing)}",
            "lead",
        ),
        *summary_blocks(content, filing),
        layout.PageBreak(),
        *layout.charts_blocks(content, drawn),
        *layout.marks_blocks(content, filing),
        *layout.intake_blocks(content, filing),
        layout.PageBreak(),
        layout.Heading("Appendix: how the robot adapted, for researchers", part=True),
        *layout.numbers_blocks(content, filing),
        *layout.learned_blocks(content),
        *layout.session_blocks(content, filing),
        *layout.windows_blocks(content),
    ]

"""The session report as a PDF, drawn by reportlab: no browser, charts embedded as images."""

from __future__ import annotations

import io
from xml.sax.saxutils import escape

from reportlab import rl_config
from reportlab.lib import colors
from reportlab.lib.enums import TA_RIGHT
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle, getSampleStyleSheet
from reportlab.lib.units import cm
from reportlab.platypus import (
    Image,
    KeepTogether,
    PageBreak,
    Paragraph,
    SimpleDocTemplate,
    Spacer,
    Table,
    TableStyle,
)
from reportlab.platypus.flowables import Flowable

from app.reports import attune_version, layout
from app.reports.content import SessionContent
from app.reports.filing import Filing
from app.reports.report import report_blocks

# The charts go in as binary streams: encoding them as ASCII85, reportlab's default, ran in
# pure Python (no _rl_accel here) and took a tenth of a report's time.
rl_config.useA85 = 0

MARGIN = 1.8 * cm
# The frame's inner width: SimpleDocTemplate pads its frame by 6 pt on each side.
WIDTH = A4[0] - 2 * MARGIN - 12
HEADER = colors.HexColor("#1f4e79")
RULE = colors.HexColor("#bfbfbf")
SHADE = colors.HexColor("#f2f2f2")

_base = getSampleStyleSheet()
STYLES = {
    "title": ParagraphStyle("title", parent=_base["Title"], fontSize=18, spaceAfter=2),
    "lead": ParagraphStyle(
        "lead", parent=_base["Normal"], fontSize=11, textColor=HEADER, spaceAfter=8
    ),
    "part": ParagraphStyle(
        "part", parent=_base["Heading1"], fontSize=15, textColor=HEADER, spaceAfter=2
    ),
    "heading": ParagraphStyle(
        "heading",
        parent=_base["Heading2"],
        fontSize=12.5,
        textColor=HEADER,
        spaceBefore=10,
        spaceAfter=4,
    ),
    "body": ParagraphStyle("body", parent=_base["Normal"], fontSize=9.5, leading=12.5),
    "small": ParagraphStyle(
        "small",
        parent=_base["Normal"],
        fontSize=8,
        leading=10,
        textColor=colors.HexColor("#555555"),
    ),
    "cell": ParagraphStyle("cell", parent=_base["Normal"], fontSize=8.5, leading=10.5),
    "cell_right": ParagraphStyle(
        "cell_right", parent=_base["Normal"], fontSize=8.5, leading=10.5, alignment=TA_RIGHT
    ),
    "cell_head": ParagraphStyle(
        "cell_head", parent=_base["Normal"], fontSize=8.5, leading=10.5, textColor=colors.white
    ),
    "cell_head_right": ParagraphStyle(
        "cell_head_right",
        parent=_base["Normal"],
        fontSize=8.5,
        leading=10.5,
        textColor=colors.white,
        alignment=TA_RIGHT,
    ),
    "label": ParagraphStyle(
        "label", parent=_base["Normal"], fontSize=9.5, leading=12.5, fontName="Helvetica-Bold"
    ),
}


def _p(text: str, style: str) -> Paragraph:
    return Paragraph(escape(text), STYLES[style])


def _facts(block: layout.Facts) -> Table:
    rows = [[_p(label, "label"), _p(value, "body")] for label, value in block.rows]
    table = Table(rows, colWidths=[5.0 * cm, WIDTH - 5.0 * cm], hAlign="LEFT")
    table.setStyle(
        TableStyle(
            [
                ("VALIGN", (0, 0), (-1, -1), "TOP"),
                ("LINEBELOW", (0, 0), (-1, -1), 0.25, RULE),
                ("TOPPADDING", (0, 0), (-1, -1), 2),
                ("BOTTOMPADDING", (0, 0), (-1, -1), 2),
            ]
        )
    )
    return table


def _widths(block: layout.Table) -> list[float] | None:
    if block.widths is None:
        return None
    total = sum(block.widths)
    return [WIDTH * w / total for w in block.widths]


def _table(block: layout.Table) -> Table:
    head = [
        _p(text, "cell_head_right" if i in block.numeric else "cell_head")
        for i, text in enumerate(block.header)
    ]
    body = [
        [_p(cell, "cell_right" if i in block.numeric else "cell") for i, cell in enumerate(row)]
        for row in block.rows
    ]
    table = Table([head, *body], colWidths=_widths(block), repeatRows=1, hAlign="LEFT")
    style = [
        ("BACKGROUND", (0, 0), (-1, 0), HEADER),
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
        ("LINEBELOW", (0, 0), (-1, -1), 0.25, RULE),
        ("TOPPADDING", (0, 0), (-1, -1), 1.5),
        ("BOTTOMPADDING", (0, 0), (-1, -1), 1.5),
    ]
    style += [("BACKGROUND", (0, i), (-1, i), SHADE) for i in range(2, len(body) + 1, 2)]
    table.setStyle(TableStyle(style))
    return table


def _signature(block: layout.Signature) -> Table:
    """A line to sign on per entry, what goes on it written below, side by side."""
    gap = 1.0 * cm
    cells: list[Flowable | str] = []
    for text in block.lines:
        cells += [_p(text, "small"), ""]
    width = (WIDTH - gap * (len(block.lines) - 1)) / len(block.lines)
    table = Table(
        [cells[:-1]], colWidths=[width, gap] * (len(block.lines) - 1) + [width], hAlign="LEFT"
    )
    lines = [("LINEABOVE", (i, 0), (i, 0), 0.8, colors.black) for i in range(0, len(cells), 2)]
    table.setStyle(TableStyle([*lines, ("TOPPADDING", (0, 0), (-1, -1), 2)]))
    return KeepTogether([Spacer(1, 36), table])


def _flowables(blocks: list[layout.Block]) -> list[Flowable]:
    story: list[Flowable] = []
    pending: list[Flowable] = []  # headings stay with what follows them
    for block in blocks:
        if isinstance(block, layout.Heading):
            pending.append(_p(block.text, "part" if block.part else "heading"))
            continue
        if isinstance(block, layout.Paragraph):
            flowable: Flowable = _p(block.text, block.kind if block.kind in STYLES else "body")
        elif isinstance(block, layout.Facts):
            flowable = _facts(block)
        elif isinstance(block, layout.Table):
            flowable = _table(block)
        elif isinstance(block, layout.Signature):
            flowable = _signature(block)
        elif isinstance(block, layout.Figure):
            chart = block.chart
            flowable = Image(
                io.BytesIO(chart.png), width=chart.width_cm * cm, height=chart.height_cm * cm
            )
        else:
            story.append(PageBreak())
            continue
        if pending:
            story.append(KeepTogether([*pending, flowable]))
            pending = []
        else:
            story.append(flowable)
        story.append(Spacer(1, 4))
    return story


def render_pdf(content: SessionContent, filing: Filing) -> bytes:
    """The report as PDF bytes: A4, page numbers, a pseudonymous footer."""
    buffer = io.BytesIO()
    title = f"Session report: patient {content.patient_code}, session {content.session_id}"
    footer = (
        f"Attune {attune_version()} \u00b7 patient {content.patient_code} \u00b7 session "
        f"{content.session_id} \u00b7 made {layout.stamp(filing.exported_at, filing)} \u00b7 "
        "pseudonymous: no names"
    )

    def on_page(canvas, document) -> None:
        canvas.saveState()
        canvas.setFont("Helvetica", 7.5)
        canvas.setFillColor(colors.HexColor("#666666"))
        canvas.drawString(MARGIN, 1.0 * cm, footer)
        canvas.drawRightString(A4[0] - MARGIN, 1.0 * cm, f"page {document.page}")
        canvas.restoreState()

    document = SimpleDocTemplate(
        buffer,
        pagesize=A4,
        leftMargin=MARGIN,
        rightMargin=MARGIN,
        topMargin=1.5 * cm,
        bottomMargin=1.6 * cm,
        title=title,
        author="Attune",
        subject="Socially assistive robot therapy session report",
        creator=f"Attune {attune_version()}",
    )
    story = [_p("Session report", "title"), *_flowables(report_blocks(content, filing, 17.0))]
    document.build(story, onFirstPage=on_page, onLaterPages=on_page)
    return buffer.getvalue()

"""The session report as one self-contained HTML page: inline CSS, charts as PNG data URIs."""

from __future__ import annotations

import base64
from html import escape

from app.reports import attune_version, layout
from app.reports.content import SessionContent
from app.reports.filing import Filing
from app.reports.report import report_blocks

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif;
  color: #222; max-width: 60rem; margin: 1.5rem auto; padding: 0 1rem; line-height: 1.4; }
h1 { font-size: 1.6rem; margin: 0 0 .2rem; }
h2 { font-size: 1.15rem; color: #1f4e79; margin: 1.6rem 0 .4rem;
  border-bottom: 1px solid #bfbfbf; padding-bottom: .15rem; }
p.lead { color: #1f4e79; font-size: 1.05rem; margin-top: 0; }
p.small { font-size: .82rem; color: #555; }
table { border-collapse: collapse; width: 100%; font-size: .9rem; margin: .3rem 0; }
th, td { text-align: left; vertical-align: top; padding: .2rem .45rem;
  border-bottom: 1px solid #ddd; }
thead th { background: #1f4e79; color: #fff; font-weight: 600; }
tbody tr:nth-child(even) { background: #f4f4f4; }
table.facts th { width: 14rem; background: none; color: #222; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: .5rem 0; }
figure img { max-width: 100%; height: auto; }
h2.part { font-size: 1.4rem; border-bottom: 2px solid #1f4e79; margin-top: 2.5rem; }
div.signature { display: flex; gap: 3rem; margin: 3rem 0 1rem; }
div.signature span { flex: 3; border-top: 1px solid #222; padding-top: .2rem;
  font-size: .82rem; color: #555; }
div.signature span + span { flex: 2; }
hr.page { border: 0; margin: 0; }
footer { margin-top: 2rem; font-size: .8rem; color: #666; }
@media print { body { margin: 0; max-width: none; } h2 { break-after: avoid; }
  figure, tr, div.signature { break-inside: avoid; } hr.page { break-after: page; } }
"""


def _block(block: layout.Block) -> str:
    if isinstance(block, layout.Heading):
        kind = ' class="part"' if block.part else ""
        return f"<h2{kind}>{escape(block.text)}</h2>"
    if isinstance(block, layout.Signature):
        lines = "".join(f"<span>{escape(text)}</span>" for text in block.lines)
        return f'<div class="signature">{lines}</div>'
    if isinstance(block, layout.Paragraph):
        kind = f' class="{block.kind}"' if block.kind != "body" else ""
        return f"<p{kind}>{escape(block.text)}</p>"
    if isinstance(block, layout.Facts):
        rows = "".join(
            f"<tr><th scope='row'>{escape(label)}</th><td>{escape(value)}</td></tr>"
            for label, value in block.rows
        )
        return f'<table class="facts"><tbody>{rows}</tbody></table>'
    if isinstance(block, layout.Table):
        head = "".join(f"<th scope='col'>{escape(text)}</th>" for text in block.header)
        body = "".join(
            "<tr>"
            + "".join(
                f'<td class="num">{escape(cell)}</td>'
                if i in block.numeric
                else f"<td>{escape(cell)}</td>"
                for i, cell in enumerate(row)
            )
            + "</tr>"
            for row in block.rows
        )
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    if isinstance(block, layout.Figure):
        chart = block.chart
        data = base64.b64encode(chart.png).decode("ascii")
        return (
            f'<figure><img src="data:image/png;base64,{data}" alt="{escape(chart.caption)}">'
            "</figure>"
        )
    return '<hr class="page">'  # a page break, in print


def render_html(content: SessionContent, filing: Filing) -> str:
    """The report as an HTML document that loads nothing from anywhere else."""
    title = f"Session report: patient {content.patient_code}, session {content.session_id}"
    body = "\n".join(_block(b) for b in report_blocks(content, filing, 17.0))
    footer = (
        f"Attune {attune_version()} \u00b7 made {layout.stamp(filing.exported_at, filing)} \u00b7 "
        "pseudonymous: the patient is known here only by their clinic code"
    )
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        # Nothing external may load: not a font, not a script, not an image.
        '<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; '
        "img-src data:; style-src 'unsafe-inline'\">"
        f"<title>{escape(title)}</title><style>{CSS}</style></head>\n"
        f"<body><h1>Session report</h1>\n{body}\n<footer>{escape(footer)}</footer></body></html>\n"
    )

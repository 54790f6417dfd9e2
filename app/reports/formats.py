"""The one registry of a session's export formats: every list of formats is derived from it.

Adding a format is one module with a renderer and one ``register_format`` call below; the
API's format enum, its help text, GET /api/report-formats and the tests follow.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass

from app.reports import csv_export, fhir
from app.reports.content import SessionContent
from app.reports.filing import Filing
from app.reports.html import render_html

NAME = re.compile(r"^[a-z][a-z0-9-]{0,15}$")


Renderer = Callable[[SessionContent, Filing], bytes]


@dataclass(frozen=True)
class ExportFormat:
    """One format: its name in the API, how a clinician reads it, its file, its renderer."""

    name: str
    label: str
    help: str  # what the file is, for the API's documentation
    media_type: str
    extension: str
    inline: bool  # the browser shows it in its tab; otherwise it is saved as a file
    render: Renderer


FORMATS: dict[str, ExportFormat] = {}


def register_format(export_format: ExportFormat) -> ExportFormat:
    """Add a format to the registry; a bad or repeated name is refused."""
    if not NAME.match(export_format.name):
        raise ValueError(
            f"format name {export_format.name!r} must be 1-16 lowercase letters, digits or "
            "dashes, starting with a letter"
        )
    if export_format.name in FORMATS:
        raise ValueError(f"format {export_format.name!r} is already registered")
    if not export_format.label or not export_format.media_type or not export_format.extension:
        raise ValueError(f"format {export_format.name!r} needs a label, media type and extension")
    FORMATS[export_format.name] = export_format
    return export_format


def get_format(name: str) -> ExportFormat:
    try:
        return FORMATS[name]
    except KeyError:
        raise ValueError(f"unknown format {name!r}; the formats are {', '.join(FORMATS)}") from None


def format_help() -> str:
    """Every format with what it is, in one sentence for the API's documentation."""
    return ", ".join(f"{f.name} ({f.help})" for f in FORMATS.values())


# --- the formats ---------------------------------------------------------------------------


def _json(content: SessionContent, filing: Filing) -> bytes:
    return json.dumps(content.document, indent=2).encode("utf-8")


def _fhir(content: SessionContent, filing: Filing) -> bytes:
    bundle = fhir.bundle(content, exported_at=filing.exported_at)
    return json.dumps(bundle, indent=2).encode("utf-8")


def _csv(content: SessionContent, filing: Filing) -> bytes:
    return csv_export.session_zip(content, exported_at=filing.exported_at)


def _html(content: SessionContent, filing: Filing) -> bytes:
    return render_html(content, filing).encode("utf-8")


def _pdf(content: SessionContent, filing: Filing) -> bytes:
    # ReportLab is the PDF's alone: the server imports it at the first PDF, not at start-up.
    from app.reports.pdf import render_pdf

    return render_pdf(content, filing)


register_format(
    ExportFormat(
        name="pdf",
        label="PDF report",
        help="a report to read or print",
        media_type="application/pdf",
        extension="pdf",
        inline=True,
        render=_pdf,
    )
)
register_format(
    ExportFormat(
        name="html",
        label="Report as a web page",
        help="the same report as one page",
        media_type="text/html; charset=utf-8",
        extension="html",
        inline=True,
        render=_html,
    )
)
register_format(
    ExportFormat(
        name="csv",
        label="CSV tables (zip)",
        help="a zip of sessions.csv, windows.csv, events.csv and data_dictionary.csv",
        media_type="application/zip",
        extension="csv.zip",
        inline=False,
        render=_csv,
    )
)
register_format(
    ExportFormat(
        name="json",
        label="JSON (for import)",
        help="the whole session, importable with `attune session import`",
        media_type="application/json",
        extension="json",
        inline=False,
        render=_json,
    )
)
register_format(
    ExportFormat(
        name="fhir",
        label="FHIR bundle",
        help="a FHIR R4B Bundle",
        media_type="application/fhir+json",
        extension="fhir.json",
        inline=False,
        render=_fhir,
    )
)

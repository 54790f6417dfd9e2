"""The one registry of export formats: GET /api/report-formats and every report follow it."""

from __future__ import annotations

import pytest
from report_helpers import Played

from app.reports.formats import FORMATS, ExportFormat, register_format


def test_report_formats_lists_the_registry_and_each_report_is_served_as_listed(played: Played):
    response = played.client.get("/api/report-formats", headers=played.headers)
    assert response.status_code == 200
    items = response.json()["items"]
    assert [i["name"] for i in items] == list(FORMATS) == ["pdf", "html", "csv", "json", "fhir"]
    for item in items:
        assert set(item) == {"name", "label", "media_type", "extension", "inline"}
        assert item["label"]
        report = played.report(item["name"])
        assert report.headers["content-type"] == item["media_type"]
        disposition = "inline" if item["inline"] else "attachment"
        assert report.headers["content-disposition"] == (
            f'{disposition}; filename="attune-P-0001-session-{played.id}-2025-03-03.'
            f'{item["extension"]}"'
        )
    assert [i["name"] for i in items if i["inline"]] == ["pdf", "html"]


def test_report_formats_needs_a_signed_in_clinician(client):
    assert client.get("/api/report-formats").status_code == 401


def test_the_api_documents_every_registered_format(client):
    schema = client.get("/openapi.json").json()
    operation = schema["paths"]["/api/sessions/{session_id}/report"]["get"]
    (parameter,) = [p for p in operation["parameters"] if p["name"] == "format"]
    assert parameter["schema"]["enum"] == list(FORMATS)
    for export_format in FORMATS.values():
        assert f"{export_format.name} ({export_format.help})" in parameter["description"]
    assert set(operation["responses"]["200"]["content"]) == {f.media_type for f in FORMATS.values()}


@pytest.mark.parametrize(
    ("name", "refused"),
    [("pdf", "already registered"), ("PDF!", "lowercase"), ("", "lowercase")],
)
def test_a_format_with_a_taken_or_bad_name_is_refused(name: str, refused: str):
    candidate = ExportFormat(
        name=name,
        label="Another",
        help="another file",
        media_type="text/plain",
        extension="txt",
        inline=False,
        render=lambda content, filing: b"",
    )
    with pytest.raises(ValueError, match=refused):
        register_format(candidate)
    assert list(FORMATS) == ["pdf", "html", "csv", "json", "fhir"]

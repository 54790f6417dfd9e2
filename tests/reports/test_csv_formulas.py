"""CSV cells that a spreadsheet would run as formulas are written as text (OWASP)."""

from __future__ import annotations

import csv
import io

from report_helpers import play_full, unzip

from app.reports.csv_export import neutralised


def rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def test_formula_like_codes_and_notes_are_quoted_in_every_table(
    client, alice, make_patient, new_session
):
    patient = make_patient("-2-3")
    s = play_full(new_session(patient))
    for path, params in (
        (s.url("/report"), {"format": "csv"}),
        ("/api/studies/export", {"patient_ids": str(patient)}),
    ):
        response = client.get(path, headers=alice, params=params)
        assert response.status_code == 200, response.text
        files = unzip(response.content)
        for name in ("sessions.csv", "windows.csv", "events.csv"):
            table = rows(files[name])
            assert {r["patient_code"] for r in table} == {"'-2-3"}, name
        cells = [c for r in rows(files["events.csv"]) for c in r.values()]
        assert not [c for c in cells if c[:1] in ("=", "+", "@", "\t", "\r")]
        assert not [c for c in cells if c.startswith("-") and not c[1:2].isdigit()]
        assert "single quote" in files["data_dictionary.csv"]


def test_neutralised_leaves_plain_text_alone():
    for text in ("=1+2", "+1", "-A1", "@SUM(A1)", "\tx", "\rx"):
        assert neutralised(text) == "'" + text
    for text in ("P-0001", "a=b", "", "'quoted"):
        assert neutralised(text) == text

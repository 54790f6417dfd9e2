"""The study page's "Download study data" button, and its table on a tablet."""

from __future__ import annotations

import csv
import io
import re
import zipfile

from harness import TABLET, add_patient, finished_session, sign_in
from playwright.sync_api import Page, expect


def test_the_study_page_downloads_the_chosen_participants_data(page: Page, api, tmp_path):
    chosen = add_patient(api, "S-11", "introvert")
    left_out = add_patient(api, "S-12", "introvert")
    sessions = {p["code"]: finished_session(api, p["id"], seed=30) for p in (chosen, left_out)}
    sign_in(page)
    page.get_by_role("link", name="Study").click()
    expect(page.locator(".patient-group input[type=checkbox]")).to_have_count(2)
    page.get_by_label("S-12 (introvert)").uncheck()
    download_button = page.get_by_role("link", name="Download study data")
    expect(download_button).to_be_visible()
    with page.expect_download() as caught:
        download_button.click()
    download = caught.value
    assert re.fullmatch(r"attune-study-\d{4}-\d\d-\d\d-\d{6}\.zip", download.suggested_filename)
    path = tmp_path / download.suggested_filename
    download.save_as(path)
    with zipfile.ZipFile(path) as archive:
        assert {"sessions.csv", "windows.csv", "events.csv", "data_dictionary.csv"} <= set(
            archive.namelist()
        )
        rows = list(csv.DictReader(io.StringIO(archive.read("sessions.csv").decode("utf-8"))))
    assert [(r["patient_code"], int(r["session_id"])) for r in rows] == [
        ("S-11", sessions["S-11"]["id"])
    ]
    # With nobody chosen there is nothing to download.
    page.get_by_role("button", name="Select none").click()
    expect(download_button).to_be_hidden()


def test_the_prefers_column_is_not_clipped_on_a_tablet(page: Page, api):
    for code in ("S-21", "S-22"):
        patient = add_patient(api, code, "extrovert")
        finished_session(api, patient["id"], seed=40)
    page.set_viewport_size(TABLET)
    sign_in(page)
    page.get_by_role("link", name="Study").click()
    table = page.locator("#study-extrovert ~ .table-wrap table")
    prefers = table.get_by_role("columnheader", name="Prefers")
    expect(prefers).to_be_visible()
    wrap = page.locator("#study-extrovert ~ .table-wrap").bounding_box()
    for cell in [prefers, *table.locator("tbody tr td:last-child").all()]:
        box = cell.bounding_box()
        assert box["x"] + box["width"] <= wrap["x"] + wrap["width"] + 0.5, cell.inner_text()

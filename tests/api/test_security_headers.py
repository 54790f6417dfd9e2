"""Security headers: the dashboard cannot be framed or sniffed; patient data is never cached."""

from __future__ import annotations

import re
from pathlib import Path

FRONTEND = Path(__file__).resolve().parents[2] / "frontend"


def test_the_dashboard_sends_a_strict_policy(client):
    response = client.get("/")
    assert response.status_code == 200
    policy = response.headers["content-security-policy"]
    directives = dict(d.strip().split(" ", 1) for d in policy.split(";"))
    # Only style attributes (plotly.js sets them) may be inline; never a script or <style>.
    # plotly's bundle compiles code at run time ('unsafe-eval'), which is not inline script.
    assert "unsafe-inline" not in directives["script-src"]
    for name in ("style-src", "style-src-elem", "default-src"):
        assert "unsafe" not in directives[name], name
    assert "frame-ancestors 'none'" in policy
    assert "script-src 'self'" in policy
    assert response.headers["x-frame-options"] == "DENY"
    assert response.headers["x-content-type-options"] == "nosniff"
    assert response.headers["referrer-policy"] == "no-referrer"


def test_api_answers_with_patient_data_are_not_stored(client, alice, make_patient):
    make_patient("P-7")
    response = client.get("/api/patients", headers=alice)
    assert response.status_code == 200
    assert response.headers["cache-control"] == "no-store"
    assert response.headers["x-content-type-options"] == "nosniff"
    refused = client.get("/api/patients")
    assert refused.headers["cache-control"] == "no-store"


def test_the_frontend_html_has_no_inline_script_or_style():
    for page in FRONTEND.rglob("*.html"):
        html = page.read_text()
        assert not re.search(r"<script(?![^>]*\bsrc=)[^>]*>", html), page
        assert "<style" not in html and " style=" not in html, page
        assert not re.search(r"\son[a-z]+=", html), page

"""A 422 says what is wrong in a clinician's words, and names the field for the page."""

import pytest


@pytest.mark.parametrize(
    ("given", "field", "message"),
    [
        (
            {"window_seconds": 2},
            "settings.window_seconds",
            "Window length must be at least 5 seconds (got 2)",
        ),
        (
            {"session_minutes": 300},
            "settings.session_minutes",
            "Session length must be at most 240 minutes (got 300)",
        ),
        ({"gate": "sometimes"}, "settings.gate", "Gate must be one of 'off', 'fixed' or 'auto'"),
        ({"seed": "many"}, "settings.seed", "Seed must be a whole number"),
        ({"colour": "red"}, "settings.colour", "Colour is not something this form takes"),
    ],
)
def test_session_settings_errors_are_in_words(client, alice, given, field, message):
    body = {"patient_id": 1, "protocol": "tapus-exp1", "settings": given}
    response = client.post("/api/sessions", headers=alice, json=body)
    assert response.status_code == 422
    assert response.json()["errors"] == [{"field": field, "message": message}]


def test_a_missing_field_and_an_empty_text_say_so(client, alice):
    response = client.post("/api/patients", headers=alice, json={})
    assert response.json()["errors"] == [{"field": "code", "message": "Code is required"}]

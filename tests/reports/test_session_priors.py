"""A session starts from the patient's last one or from the clinic's: through the API, and
through a JSON export and import on another server."""

from __future__ import annotations

import json

import pytest
from report_helpers import Played, add_patient, as_json, at

from app.accounts.models import Clinician
from app.db import utcnow
from app.reports.importer import import_session

# Exercises per window by style: this patient does best with style 3.
BY_STYLE = {1: 3, 2: 6, 3: 12, 4: 6}


def finish(s: Played) -> Played:
    """Ten windows in which the patient exercises as BY_STYLE says; the session ends."""
    s.post("start", at=at(0))
    for index in range(10):
        style = s.read()["behaviour"][0]["level"]
        s.window(index * 30, index * 30 + 30, BY_STYLE[style])
    assert s.read()["status"] == "finished"
    return s


def session(client, headers, patient_id, expect=201, learner="thompson", **settings):
    body = {
        "patient_id": patient_id,
        "protocol": settings.pop("protocol", "tapus-exp1"),
        "learner": learner,
        "clock": "simulated",
        "settings": {"seed": 5, "session_minutes": 5, **settings},
    }
    response = client.post("/api/sessions", headers=headers, json=body)
    assert response.status_code == expect, response.text
    return Played(client, headers, response.json()) if expect == 201 else response.json()


def test_the_next_session_starts_from_the_last_and_says_so(client, alice):
    patient = add_patient(client, alice)
    first = finish(session(client, alice, patient))
    assert first.read()["prior"] == {"source": "none", "sessions": [], "patients": 0}
    learnt = first.read()["learner_summary"]["best"]
    # What the new-session page shows before the clinician chooses.
    query = {"patient_id": patient, "protocol": "tapus-exp1", "learner": "thompson"}
    choices = client.get("/api/priors", params=query, headers=alice).json()
    assert choices["default"] == {"source": "patient", "sessions": [first.id], "patients": 1}
    assert choices["patient"]["available"] is True
    assert choices["population"]["available"] is False
    assert "at least 5 other introvert patients" in choices["population"]["why"]
    second = session(client, alice, patient)
    read = second.read()
    assert read["prior"] == {"source": "patient", "sessions": [first.id], "patients": 1}
    # It begins where the first session's posterior says the patient does best.
    assert {p["name"]: p["level"] for p in read["behaviour"]} == learnt
    finish(second)
    third = session(client, alice, patient)
    assert third.read()["prior"]["sessions"] == [first.id, second.id]
    # Asked for nothing, or for a different learner, it starts afresh.
    assert session(client, alice, patient, prior="none").read()["prior"]["source"] == "none"
    pgrl = session(client, alice, patient, learner="pgrl").read()
    assert pgrl["prior"]["source"] == "none"


def test_the_prior_survives_export_and_import(client, alice, other_clinic):
    patient = add_patient(client, alice)
    first = finish(session(client, alice, patient))
    second = finish(session(client, alice, patient))
    document = as_json(second.report("json"))
    other = other_clinic
    with other.app.state.sessionmaker() as db, db.begin():
        carol = db.query(Clinician).filter_by(username="carol").one()
        imported = import_session(
            db, document=json.loads(json.dumps(document)), clinician=carol, now=utcnow()
        ).session.id
    url = f"/api/sessions/{imported}"
    read = other.client.get(url, headers=other.headers).json()
    assert read["prior"] == {"source": "patient", "sessions": [first.id], "patients": 1}
    assert read["learner_summary"] == second.read()["learner_summary"]
    verdict = other.client.get(url + "/verify", headers=other.headers).json()
    assert verdict["consistent"] is True
    # On the other server the imported session is the patient's last: the next starts from it.
    nxt = session(other.client, other.headers, read["patient_id"])
    assert nxt.read()["prior"]["source"] == "patient"
    assert nxt.read()["prior"]["sessions"][-1] == imported


def test_a_population_prior_is_an_aggregate_of_the_same_protocol_and_personality(
    client, alice, bob
):
    for k in range(3):
        finish(session(client, alice, add_patient(client, alice, f"A-{k}")))
    for k in range(2):  # another clinician's patients count, but are never shown
        finish(session(client, bob, add_patient(client, bob, f"B-{k}")))
    # Neither another personality nor another protocol counts.
    finish(session(client, alice, add_patient(client, alice, "E-1", personality="extrovert")))
    finish(session(client, alice, add_patient(client, alice, "X-1"), protocol="tapus-exp2"))
    newcomer = add_patient(client, alice, "N-1")
    # Five patients are enough when asked for, not yet by default (20).
    assert session(client, alice, newcomer).read()["prior"]["source"] == "none"
    s = session(client, alice, newcomer, prior="population")
    response = client.get(s.url(), headers=alice)
    assert response.json()["prior"] == {"source": "population", "sessions": [], "patients": 5}
    for secret in ("B-0", "B-1", "bob"):
        assert secret not in response.text
    # One extrovert is too few: their preferences could be read off the aggregate.
    bobs = add_patient(client, bob, "B-new", personality="extrovert")
    problem = session(client, bob, bobs, expect=422, prior="population")
    assert "at least 5 other extrovert patients; the clinic has 1" in json.dumps(problem)


def test_why_a_prior_is_not_available_is_said_for_a_clinician(client, alice):
    patient = add_patient(client, alice)
    query = {"patient_id": patient, "protocol": "tapus-exp1", "learner": "thompson"}
    choices = client.get("/api/priors", params=query, headers=alice).json()
    assert choices["patient"] == {
        "available": False,
        "why": "the patient has no finished thompson session with protocol tapus-exp1 "
        "as an introvert",
    }
    population = choices["population"]["why"]
    assert "at least 5 other introvert patients; the clinic has 0" in population
    # Not the API's field name nor the values to send: the page shows it as it is.
    for api_wording in ("settings.prior", "choose", "'"):
        assert api_wording not in choices["patient"]["why"] + population
    fixed = client.get("/api/priors", params={**query, "learner": "fixed"}, headers=alice).json()
    assert fixed["patient"]["why"] == "the fixed learner learns nothing to start from"


@pytest.mark.parametrize(
    ("prior", "learner", "message"),
    [
        ("patients", "thompson", "prior"),
        (5, "thompson", "prior"),
        ("", "thompson", "prior"),
        ("patient", "thompson", "no finished thompson session"),
        ("population", "thompson", "at least 5 other introvert patients"),
        ("patient", "fixed", "learns nothing"),
    ],
)
def test_a_bad_prior_is_refused_with_a_message(client, alice, prior, learner, message):
    patient = add_patient(client, alice)
    body = session(client, alice, patient, expect=422, learner=learner, prior=prior)
    assert message in json.dumps(body)
    assert client.get("/api/sessions", headers=alice).json()["items"] == []

"""Patients: pseudonymous codes, each clinician's own patients, an admin sees everyone's."""

from __future__ import annotations

from datetime import datetime, timedelta

import pytest
from sqlalchemy import func, select

from app.db import utcnow
from app.patients.models import Patient


def create(client, headers, code: str, **fields):
    response = client.post("/api/patients", headers=headers, json={"code": code, **fields})
    assert response.status_code == 201, response.text
    return response.json()


def codes(response) -> list[str]:
    assert response.status_code == 200, response.text
    return [p["code"] for p in response.json()]


def test_register_a_patient(client, alice):
    response = client.post(
        "/api/patients", headers=alice, json={"code": "P-0012", "birth_year": 1957}
    )
    assert response.status_code == 201
    body = response.json()
    me = client.get("/api/auth/me", headers=alice).json()
    assert set(body) == {"id", "code", "birth_year", "clinician_id", "created_at", "personality"}
    assert body["code"] == "P-0012"
    assert body["birth_year"] == 1957
    assert body["clinician_id"] == me["id"]
    assert body["personality"] is None
    assert abs(datetime.fromisoformat(body["created_at"]) - utcnow()) < timedelta(minutes=1)
    again = client.get(f"/api/patients/{body['id']}", headers=alice)
    assert again.status_code == 200
    assert again.json() == body


def test_birth_year_is_optional_and_the_code_is_stripped(client, alice):
    body = create(client, alice, "  P-7_a.b  ")
    assert body["code"] == "P-7_a.b"
    assert body["birth_year"] is None


def test_the_current_year_is_a_valid_birth_year(client, alice):
    assert create(client, alice, "P-1", birth_year=utcnow().year)["birth_year"] == utcnow().year
    assert create(client, alice, "P-2", birth_year=1900)["birth_year"] == 1900


def test_a_duplicate_code_is_409_naming_it(client, alice, bob):
    create(client, alice, "P-0012")
    for headers, code in ((alice, "P-0012"), (bob, "P-0012"), (alice, "p-0012")):
        response = client.post("/api/patients", headers=headers, json={"code": code})
        assert response.status_code == 409
        assert code in response.json()["detail"]
    assert codes(client.get("/api/patients", headers=bob)) == []


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"code": "P-1", "name": "Jane Doe"}, "name"),
        ({"code": ""}, "code"),
        ({"code": "   "}, "code"),
        ({"code": "P 12"}, "code"),
        ({"code": "P/12"}, "code"),
        ({"code": "Pé-1"}, "code"),
        ({"code": "P" * 33}, "code"),
        ({"code": 12}, "code"),
        ({}, "code"),
        ({"code": "P-1", "birth_year": 1850}, "birth_year"),
        ({"code": "P-1", "birth_year": utcnow().year + 1}, "birth_year"),
        ({"code": "P-1", "birth_year": "nineteen"}, "birth_year"),
    ],
)
def test_bad_input_is_422_naming_the_field(app, client, alice, body, field):
    response = client.post("/api/patients", headers=alice, json=body)
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert detail.startswith(f"{field}: ")
    assert [e["field"] for e in response.json()["errors"]] == [field]
    with app.state.sessionmaker() as db:
        assert db.scalar(select(func.count()).select_from(Patient)) == 0


def test_bad_code_and_birth_year_messages_say_what_is_allowed(client, alice):
    bad_code = client.post("/api/patients", headers=alice, json={"code": "Jane Doe"})
    assert bad_code.json()["detail"] == (
        "code: Code must be 1-32 characters: letters, digits, '-', '_' or '.'"
    )
    # A name typed into the code field is not echoed back.
    assert "Jane" not in bad_code.text
    year = utcnow().year
    old = client.post("/api/patients", headers=alice, json={"code": "P-1", "birth_year": 1850})
    assert old.json()["detail"] == (
        f"birth_year: Birth year must be between 1900 and {year} (got 1850)"
    )


def test_a_clinician_sees_only_their_own_patients(client, alice, bob):
    mine = create(client, alice, "P-A1")
    assert codes(client.get("/api/patients", headers=bob)) == []
    response = client.get(f"/api/patients/{mine['id']}", headers=bob)
    assert response.status_code == 404
    assert response.json()["detail"] == f"patient {mine['id']} not found"


def test_another_clinicians_patient_looks_exactly_like_a_missing_one(client, alice, bob):
    mine = create(client, alice, "P-A1")
    theirs = client.get(f"/api/patients/{mine['id']}", headers=bob)
    missing = client.get("/api/patients/999", headers=bob)
    assert theirs.status_code == missing.status_code == 404
    assert theirs.json()["detail"].replace(str(mine["id"]), "N") == (
        missing.json()["detail"].replace("999", "N")
    )


def test_an_admin_sees_every_patient(client, alice, bob, admin):
    a = create(client, alice, "P-A1")
    b = create(client, bob, "P-B1")
    assert codes(client.get("/api/patients", headers=admin)) == ["P-B1", "P-A1"]
    for patient in (a, b):
        response = client.get(f"/api/patients/{patient['id']}", headers=admin)
        assert response.status_code == 200
        assert response.json()["clinician_id"] == patient["clinician_id"]


def test_patients_are_listed_newest_first(client, alice):
    for code in ("P-1", "P-2", "P-3"):
        create(client, alice, code)
    assert codes(client.get("/api/patients", headers=alice)) == ["P-3", "P-2", "P-1"]


def test_search_is_a_case_insensitive_substring_of_the_code(client, alice, bob):
    for code in ("Ward3-0012", "WARD3-0099", "ward4-0012"):
        create(client, alice, code)
    create(client, bob, "ward3-bob")
    search = client.get("/api/patients", headers=alice, params={"search": "ward3"})
    assert codes(search) == ["WARD3-0099", "Ward3-0012"]
    assert codes(client.get("/api/patients", headers=alice, params={"search": "0012"})) == [
        "ward4-0012",
        "Ward3-0012",
    ]
    assert codes(client.get("/api/patients", headers=alice, params={"search": "nothing"})) == []
    assert len(codes(client.get("/api/patients", headers=alice, params={"search": ""}))) == 3


def test_search_treats_underscore_and_percent_literally(client, alice):
    create(client, alice, "A_1")
    create(client, alice, "AB1")
    assert codes(client.get("/api/patients", headers=alice, params={"search": "_"})) == ["A_1"]
    assert codes(client.get("/api/patients", headers=alice, params={"search": "%"})) == []


def test_a_patient_id_that_is_not_a_number_is_422(client, alice):
    response = client.get("/api/patients/abc", headers=alice)
    assert response.status_code == 422
    assert response.json()["detail"].startswith("patient_id: ")

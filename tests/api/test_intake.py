"""Personality intake: scoring through the API, the stored result, and the patient's personality."""

from __future__ import annotations

import pytest
from sqlalchemy import func, select

from app.intake.instruments import INSTRUMENTS
from app.intake.models import Intake

MINI = "mini-ipip-extraversion"
IPIP10 = "ipip-big5-extraversion-10"


@pytest.fixture
def patient(client, alice) -> int:
    response = client.post("/api/patients", headers=alice, json={"code": "P-0012"})
    assert response.status_code == 201
    return response.json()["id"]


def intake(client, headers, patient_id: int, **body):
    return client.post(f"/api/patients/{patient_id}/intake", headers=headers, json=body)


def intake_rows(app) -> int:
    with app.state.sessionmaker() as db:
        return db.scalar(select(func.count()).select_from(Intake))


def test_instruments_are_listed_for_the_ui(client, alice):
    response = client.get("/api/instruments", headers=alice)
    assert response.status_code == 200
    assert response.json() == [i.to_json() for i in INSTRUMENTS.values()]
    mini = next(i for i in response.json() if i["name"] == MINI)
    assert [item["keyed"] for item in mini["items"]] == ["+", "-", "+", "-"]
    assert [r["value"] for r in mini["responses"]] == [1, 2, 3, 4, 5]


def test_epi_scores_give_an_extrovert_and_are_stored(app, client, alice, patient):
    response = intake(client, alice, patient, instrument="epi", scores={"E": 19, "N": 8, "L": 2})
    assert response.status_code == 201
    body = response.json()
    assert set(body) == {
        "id", "patient_id", "instrument", "version", "scores", "extraversion", "threshold",
        "personality", "flags", "answers", "created_at",
    }  # fmt: skip
    assert body["patient_id"] == patient
    assert body["instrument"] == "epi"
    assert body["version"] == "1"
    assert body["scores"] == {"E": 19, "N": 8, "L": 2}
    assert body["extraversion"] == 19
    # The default EPI cut-off is the setting epi_extraversion_threshold (12).
    assert body["threshold"] == 12
    assert body["personality"] == "extrovert"
    assert body["flags"] == []
    assert body["answers"] is None
    me = client.get("/api/auth/me", headers=alice).json()
    with app.state.sessionmaker() as db:
        row = db.get(Intake, body["id"])
        assert row.clinician_id == me["id"]
        assert (row.instrument, row.version, row.scores) == ("epi", "1", {"E": 19, "N": 8, "L": 2})


@pytest.mark.parametrize(
    ("e", "personality"),
    [(11, "introvert"), (12, "extrovert"), (0, "introvert"), (24, "extrovert")],
)
def test_epi_splits_at_the_threshold(client, alice, patient, e, personality):
    response = intake(client, alice, patient, instrument="epi", scores={"E": e, "N": 8, "L": 2})
    assert response.status_code == 201
    assert response.json()["personality"] == personality


def test_the_epi_default_threshold_is_the_servers_setting(client, alice, patient, settings):
    from fastapi.testclient import TestClient

    from app.main import create_app

    strict = create_app(settings.model_copy(update={"epi_extraversion_threshold": 15}))
    with TestClient(strict) as strict_client:
        scores = {"E": 13, "N": 8, "L": 2}
        response = intake(strict_client, alice, patient, instrument="epi", scores=scores)
        assert response.status_code == 201
        assert (response.json()["threshold"], response.json()["personality"]) == (15, "introvert")
        explicit = intake(
            strict_client, alice, patient, instrument="epi", scores=scores, threshold=13
        )
        assert (explicit.json()["threshold"], explicit.json()["personality"]) == (13, "extrovert")


def test_a_lie_score_of_5_is_flagged(client, alice, patient):
    high = intake(client, alice, patient, instrument="epi", scores={"E": 19, "N": 8, "L": 5})
    assert high.status_code == 201
    flags = high.json()["flags"]
    assert [f["code"] for f in flags] == ["lie_scale_high"]
    assert "faking good" in flags[0]["message"]
    low = intake(client, alice, patient, instrument="epi", scores={"E": 19, "N": 8, "L": 4})
    assert low.json()["flags"] == []


def test_mini_ipip_reverses_the_negative_items(client, alice, patient):
    # Items are keyed +, -, +, -: 4 + (6-2) + 5 + (6-1) = 18, at or above the midpoint 12.
    response = intake(client, alice, patient, instrument=MINI, answers=[4, 2, 5, 1])
    assert response.status_code == 201
    body = response.json()
    assert body["scores"] == {"extraversion": 18}
    assert body["extraversion"] == 18
    assert body["threshold"] == 12
    assert body["personality"] == "extrovert"
    assert body["answers"] == [4, 2, 5, 1]
    assert body["flags"] == []
    # The same numbers the other way round: 2 + (6-4) + 1 + (6-5) = 6, an introvert.
    other = intake(client, alice, patient, instrument=MINI, answers=[2, 4, 1, 5]).json()
    assert (other["extraversion"], other["personality"]) == (6, "introvert")


def test_mini_ipip_midpoint_counts_as_extrovert(client, alice, patient):
    # 3 + (6-3) + 3 + (6-3) = 12, exactly the midpoint.
    body = intake(client, alice, patient, instrument=MINI, answers=[3, 3, 3, 3]).json()
    assert (body["extraversion"], body["personality"]) == (12, "extrovert")


def test_ipip_10_items(client, alice, patient):
    answers = [4, 2, 3, 3, 5, 1, 4, 2, 3, 4]
    # Odd items are keyed +: 4 + 3 + 5 + 4 + 3 = 19; even items reversed: 4 + 3 + 5 + 4 + 2 = 18.
    body = intake(client, alice, patient, instrument=IPIP10, answers=answers).json()
    assert (body["extraversion"], body["threshold"], body["personality"]) == (37, 30, "extrovert")
    higher = intake(client, alice, patient, instrument=IPIP10, answers=answers, threshold=40).json()
    assert (higher["extraversion"], higher["threshold"], higher["personality"]) == (
        37,
        40,
        "introvert",
    )


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"instrument": MINI, "answers": [4, 2, 5]}, f"{MINI} has 4 items; got 3 answers"),
        (
            {"instrument": IPIP10, "answers": [3] * 11},
            f"{IPIP10} has 10 items; got 11 answers",
        ),
        ({"instrument": MINI, "answers": [4, 2, 5, 6]}, "answer to item 4"),
        ({"instrument": MINI, "answers": [4, 2, 5, True]}, "must be a whole number"),
        ({"instrument": MINI, "answers": "4251"}, "must be a list of numbers"),
        ({"instrument": MINI, "scores": {"E": 3}}, "not scale scores"),
        ({"instrument": "epi", "scores": {"E": 25, "N": 8, "L": 2}}, "E must be 0-24, not 25"),
        ({"instrument": "epi", "scores": {"E": 19, "N": 8}}, "missing L"),
        ({"instrument": "epi", "scores": {"E": 19.5, "N": 8, "L": 2}}, "whole number"),
        ({"instrument": "epi", "answers": [1, 2]}, "not answers"),
        ({"instrument": "epi", "scores": {"E": 19, "N": 8, "L": 2}, "threshold": 30}, "0-24"),
        ({"instrument": "mbti", "answers": [1]}, "unknown instrument 'mbti'"),
    ],
)
def test_invalid_intakes_are_422_with_the_instruments_message_and_store_nothing(
    app, client, alice, patient, body, message
):
    response = intake(client, alice, patient, **body)
    assert response.status_code == 422
    assert message in response.json()["detail"]
    assert intake_rows(app) == 0
    assert client.get(f"/api/patients/{patient}/intakes", headers=alice).json() == []
    assert client.get(f"/api/patients/{patient}", headers=alice).json()["personality"] is None


def test_unknown_fields_are_422(client, alice, patient):
    response = intake(client, alice, patient, instrument=MINI, answers=[3, 3, 3, 3], notes="x")
    assert response.status_code == 422
    assert response.json()["detail"].startswith("notes: ")


def test_the_patients_personality_follows_the_latest_intake(client, alice, patient):
    assert client.get(f"/api/patients/{patient}", headers=alice).json()["personality"] is None
    first = intake(client, alice, patient, instrument="epi", scores={"E": 19, "N": 8, "L": 2})
    assert client.get(f"/api/patients/{patient}", headers=alice).json()["personality"] == (
        "extrovert"
    )
    second = intake(client, alice, patient, instrument=MINI, answers=[2, 4, 1, 5])
    assert client.get(f"/api/patients/{patient}", headers=alice).json()["personality"] == (
        "introvert"
    )
    listed = client.get("/api/patients", headers=alice).json()
    assert [(p["id"], p["personality"]) for p in listed] == [(patient, "introvert")]
    history = client.get(f"/api/patients/{patient}/intakes", headers=alice).json()
    assert [i["id"] for i in history] == [second.json()["id"], first.json()["id"]]


def test_the_list_shows_each_patients_own_latest_personality(client, alice):
    ids = {}
    for code in ("P-1", "P-2", "P-3"):
        ids[code] = client.post("/api/patients", headers=alice, json={"code": code}).json()["id"]
    intake(client, alice, ids["P-1"], instrument=MINI, answers=[5, 1, 5, 1])
    intake(client, alice, ids["P-1"], instrument=MINI, answers=[1, 5, 1, 5])
    intake(client, alice, ids["P-2"], instrument=MINI, answers=[1, 5, 1, 5])
    intake(client, alice, ids["P-2"], instrument=MINI, answers=[5, 1, 5, 1])
    listed = client.get("/api/patients", headers=alice).json()
    assert [(p["code"], p["personality"]) for p in listed] == [
        ("P-3", None),
        ("P-2", "extrovert"),
        ("P-1", "introvert"),
    ]


def test_another_clinicians_patient_is_404_for_intake(app, client, alice, bob, admin, patient):
    scores = {"E": 19, "N": 8, "L": 2}
    response = intake(client, bob, patient, instrument="epi", scores=scores)
    assert response.status_code == 404
    assert response.json()["detail"] == f"patient {patient} not found"
    assert client.get(f"/api/patients/{patient}/intakes", headers=bob).status_code == 404
    assert intake_rows(app) == 0
    # An admin may record an intake for anyone's patient.
    assert intake(client, admin, patient, instrument="epi", scores=scores).status_code == 201
    assert len(client.get(f"/api/patients/{patient}/intakes", headers=alice).json()) == 1


def test_intake_for_a_missing_patient_is_404(client, alice):
    response = intake(client, alice, 999, instrument=MINI, answers=[3, 3, 3, 3])
    assert response.status_code == 404
    assert response.json()["detail"] == "patient 999 not found"


def test_an_intake_that_fails_after_it_was_written_is_rolled_back(
    app, client, alice, patient, monkeypatch
):
    from app.intake import router

    class Broken:
        @staticmethod
        def model_validate(_intake):
            raise RuntimeError("the response could not be built")

    # The row is flushed before the response is built; the request's transaction must undo it.
    monkeypatch.setattr(router, "IntakeRead", Broken)
    with pytest.raises(RuntimeError):
        intake(client, alice, patient, instrument=MINI, answers=[3, 3, 3, 3])
    assert intake_rows(app) == 0

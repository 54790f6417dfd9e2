"""The API tells which learners apply to a protocol, and refuses the others saying why."""


def test_learners_say_which_parameter_kinds_they_search_and_protocols_list_theirs(client, alice):
    learners = {item["name"]: item for item in client.get("/api/learners", headers=alice).json()}
    assert learners["thompson"]["supports"] == ["ordinal"]
    assert learners["pgrl"]["supports"] == ["ordinal", "continuous"]
    assert learners["pgrl-baseline"]["supports"] == ["ordinal", "continuous"]
    protocols = {p["name"]: p for p in client.get("/api/protocols", headers=alice).json()}
    assert "thompson" in protocols["tapus-exp1"]["learners"]
    proxemics = protocols["mitsunaga-proxemics"]["learners"]
    assert "thompson" not in proxemics and {"pgrl", "pgrl-baseline"} <= set(proxemics)
    assert "oracle" not in proxemics


def test_a_learner_that_cannot_search_the_protocols_parameters_is_422_saying_why(
    client, alice, make_patient
):
    patient = make_patient()
    body = {"patient_id": patient, "protocol": "mitsunaga-proxemics", "learner": "thompson"}
    response = client.post("/api/sessions", headers=alice, json=body)
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert "searches ordinal parameters only" in detail and "continuous" in detail
    assert "pgrl" in detail and "pgrl-baseline" in detail
    assert client.get("/api/sessions", headers=alice).json()["items"] == []
    body["learner"] = "pgrl-baseline"
    assert client.post("/api/sessions", headers=alice, json=body).status_code == 201

"""A session records the version of its learner, so a later learner replays it unchanged."""

from app.adaptation.learners import learner_class


def test_a_new_session_records_its_learner_version_and_verifies(client, make_patient, make_session):
    patient = make_patient()
    thompson = make_session(patient, learner="thompson", clock="simulated", settings={"seed": 3})
    pgrl = make_session(make_patient("P-0002"), learner="pgrl", clock="simulated")
    assert thompson.events()[0]["data"]["learner_version"] == learner_class("thompson").version
    assert pgrl.events()[0]["data"]["learner_version"] == 1
    thompson.control("start", at=thompson.at(0))
    for second in (5, 12, 20, 33, 41, 50, 65):
        thompson.exercises(thompson.event(f"e{second}", second))
    thompson.clock(90)
    verdict = client.get(thompson.url("/verify"), headers=thompson.clinician).json()
    assert verdict["consistent"] is True, verdict

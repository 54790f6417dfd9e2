"""A lost device token costs no session: the clinician issues a new one or revokes it."""

from __future__ import annotations

import pytest
from conftest import bearer

from app.api.deps import TOKEN_COOKIE


def reissue(handle, device: str, headers=None, expect: int = 200) -> dict:
    response = handle.client.post(
        handle.url(f"/device-tokens/{device}"), headers=headers or handle.clinician
    )
    assert response.status_code == expect, response.text
    return response.json()


def revoke(handle, device: str, headers=None, expect: int = 200) -> dict:
    response = handle.client.delete(
        handle.url(f"/device-tokens/{device}"), headers=headers or handle.clinician
    )
    assert response.status_code == expect, response.text
    return response.json()


def post_events(handle, token: str, *events) -> tuple[int, dict]:
    response = handle.client.post(
        handle.url("/exercise-events"), headers=bearer(token), json={"events": list(events)}
    )
    return response.status_code, response.json()


def test_a_new_scale_token_refuses_the_old_one_and_counts_exactly_once(running):
    old = running.created["scale_token"]
    assert post_events(running, old, running.event("e1", 5))[0] == 200
    entries = len(running.events())

    issued = reissue(running, "scale")
    assert issued["device"] == "scale" and issued["token"] != old
    assert "scale bridge" in issued["detail"] and "new token" in issued["detail"]
    # The old token is refused at once, and answers as a wrong token for a missing session.
    status, refused = post_events(running, old, running.event("e2", 6))
    assert status == 403
    missing = running.client.post(
        "/api/sessions/999999/exercise-events",
        headers=bearer(old),
        json={"events": [running.event("e2", 6)]},
    )
    assert missing.status_code == 403
    assert refused["detail"].replace(str(running.id), "N") == missing.json()["detail"].replace(
        "999999", "N"
    )
    # The bridge, restarted with the new token, resends what it holds: counted once.
    new = issued["token"]
    status, answer = post_events(running, new, running.event("e1", 5), running.event("e2", 6))
    assert status == 200, answer
    assert [r["status"] for r in answer["results"]] == ["duplicate", "accepted"]
    assert answer["exercise_total"] == 2
    # A token is not a therapy event: the log holds the events only.
    assert [e["type"] for e in running.events()[entries:]] == ["exercise_counted"]
    assert running.client.get(running.url("/verify"), headers=running.clinician).json()[
        "consistent"
    ]


def test_a_new_robot_token_refuses_the_old_one(running):
    old = running.robot
    issued = reissue(running, "robot")
    assert "robot controller" in issued["detail"]
    assert running.client.get(running.url("/robot-command"), headers=old).status_code == 403
    fresh = running.client.get(running.url("/robot-command"), headers=bearer(issued["token"]))
    assert fresh.status_code == 200
    # The scale's token is untouched.
    assert post_events(running, running.created["scale_token"], running.event("s1", 3))[0] == 200


def test_a_revoked_token_is_refused_until_a_new_one_is_issued(running):
    token = running.created["scale_token"]
    revoked = revoke(running, "scale")
    assert revoked == {"device": "scale", "detail": revoked["detail"]}
    assert "until you issue a new token" in revoked["detail"]
    assert post_events(running, token, running.event("r1", 2))[0] == 403
    issued = reissue(running, "scale")
    assert post_events(running, issued["token"], running.event("r1", 2))[0] == 200


def test_paused_and_unstarted_sessions_take_new_tokens_ended_ones_do_not(simulated):
    assert reissue(simulated, "robot")["token"]
    simulated.control("start", at=simulated.at(0))
    simulated.control("pause", at=simulated.at(10))
    assert reissue(simulated, "scale")["token"]
    simulated.control("stop", at=simulated.at(20))
    refused = reissue(simulated, "scale", expect=409)
    assert "expired" in refused["detail"]
    assert "expired" in revoke(simulated, "robot", expect=409)["detail"]


def test_only_the_sessions_clinician_or_an_admin_manages_its_tokens(running, bob, admin):
    token = running.created["scale_token"]
    # Another clinician learns nothing: the session is "not found", as a missing one is.
    assert reissue(running, "scale", headers=bob, expect=404)["detail"].endswith("not found")
    assert revoke(running, "scale", headers=bob, expect=404)
    assert running.client.post("/api/sessions/999999/device-tokens/scale", headers=bob).json() == {
        "detail": "session 999999 not found"
    }
    assert post_events(running, token, running.event("b1", 1))[0] == 200  # untouched
    # Nor does a device: a device token is no sign-in.
    assert reissue(running, "scale", headers=running.scale, expect=401)
    assert reissue(running, "robot", headers=admin)["token"]


def test_unknown_devices_and_a_protocol_without_motion_capture(running):
    assert reissue(running, "kettle", expect=422)
    assert "not scored by motion capture" in reissue(running, "mocap", expect=409)["detail"]


def test_a_motion_capture_session_reissues_its_mocap_token(make_patient, make_session):
    session = make_session(
        make_patient(), protocol="mitsunaga-proxemics", learner="pgrl", clock="simulated"
    )
    issued = reissue(session, "mocap")
    assert issued["token"] != session.created["mocap_token"]


@pytest.mark.parametrize("proof", [{}, {"X-Attune-CSRF": "1", "Origin": "http://evil.example"}])
def test_a_cookie_signed_reissue_needs_the_csrf_proof(client, running, proof):
    client.cookies.clear()
    signed = client.post(
        "/api/auth/token", data={"username": "alice", "password": "correct-horse-battery"}
    )
    assert signed.status_code == 200 and TOKEN_COOKIE in client.cookies
    response = client.post(running.url("/device-tokens/scale"), headers=proof)
    assert response.status_code == 403, response.text
    ours = client.post(running.url("/device-tokens/scale"), headers={"X-Attune-CSRF": "1"})
    assert ours.status_code == 200, ours.text


def test_a_new_or_revoked_token_is_in_the_audit_log(running, admin):
    reissue(running, "robot")
    revoke(running, "scale")
    page = running.client.get("/api/audit", params={"limit": 50}, headers=admin).json()
    changes = [
        (e["action"], e["target"], e["detail"]["device"])
        for e in page["items"]
        if e["action"].startswith("device_token.")
    ]
    target = f"session:{running.created['id']}"
    assert changes == [
        ("device_token.revoke", target, "scale"),
        ("device_token.reissue", target, "robot"),
    ]

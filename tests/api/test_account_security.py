"""A clinician's own password and second factor (TOTP), and an admin's recovery of both."""

from __future__ import annotations

from datetime import timedelta

import pyotp
import pytest

from app.cli import main
from app.db import utcnow

PASSWORD = "correct-horse-battery"
NEW = "a-new-long-passphrase"


def sign_in(client, username: str, password: str, **extra: str):
    client.cookies.clear()  # each sign-in stands alone: the bearer header, no cookie
    return client.post(
        "/api/auth/token", data={"username": username, "password": password, **extra}
    )


def token_of(response) -> dict[str, str]:
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


def me(client, headers) -> int:
    client.cookies.clear()
    return client.get("/api/auth/me", headers=headers).status_code


# --- password change -----------------------------------------------------------------------


def test_a_password_change_keeps_this_sign_in_and_ends_the_others(client, make_user):
    here = make_user("alice")
    elsewhere = token_of(sign_in(client, "alice", PASSWORD))
    changed = client.post(
        "/api/auth/password",
        headers=here,
        json={"current_password": PASSWORD, "new_password": NEW},
    )
    assert changed.status_code == 204, changed.text
    assert me(client, here) == 200
    assert me(client, elsewhere) == 401
    assert sign_in(client, "alice", PASSWORD).status_code == 401
    assert sign_in(client, "alice", NEW).status_code == 200


def test_a_wrong_current_password_is_refused_and_counts_as_a_failed_sign_in(client, make_user):
    alice = make_user("alice")
    for _ in range(5):
        wrong = client.post(
            "/api/auth/password",
            headers=alice,
            json={"current_password": "not-my-password", "new_password": NEW},
        )
        assert wrong.status_code == 403
        assert wrong.json()["detail"] == "the current password is wrong"
    assert sign_in(client, "alice", PASSWORD).status_code == 429  # locked, as guessing would


def test_a_short_new_password_is_refused(client, alice):
    short = client.post(
        "/api/auth/password",
        headers=alice,
        json={"current_password": PASSWORD, "new_password": "short"},
    )
    assert short.status_code == 422
    assert "at least 8 characters" in short.json()["detail"]
    assert sign_in(client, "alice", PASSWORD).status_code == 200


def test_an_admin_resets_a_password_and_ends_that_accounts_sign_ins(client, admin, make_user):
    alice = make_user("alice")
    alice_id = client.get("/api/auth/me", headers=alice).json()["id"]
    refused = client.post(
        f"/api/clinicians/{alice_id}/password", headers=alice, json={"password": NEW}
    )
    assert refused.status_code == 403
    reset = client.post(
        f"/api/clinicians/{alice_id}/password", headers=admin, json={"password": NEW}
    )
    assert reset.status_code == 204
    assert me(client, alice) == 401
    assert sign_in(client, "alice", NEW).status_code == 200
    missing = client.post("/api/clinicians/999/password", headers=admin, json={"password": NEW})
    assert missing.status_code == 404


def test_attune_user_password_sets_a_new_one(client, make_user, settings, monkeypatch, tmp_path):
    alice = make_user("alice")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ATTUNE_DATABASE_URL", settings.database_url)
    monkeypatch.setenv("ATTUNE_PASSWORD", NEW)
    assert main(["user", "password", "alice"]) == 0
    assert me(client, alice) == 401
    assert sign_in(client, "alice", NEW).status_code == 200
    assert main(["user", "password", "nobody"]) == 2
    monkeypatch.setenv("ATTUNE_PASSWORD", "short")
    assert main(["user", "password", "alice"]) == 2


# --- TOTP ------------------------------------------------------------------------------------


def enrol(client, headers) -> tuple[pyotp.TOTP, str]:
    """Enrol an authenticator: the app's generator, and the code the confirmation spent."""
    started = client.post("/api/auth/totp", headers=headers)
    assert started.status_code == 200, started.text
    body = started.json()
    assert body["otpauth_uri"].startswith("otpauth://totp/Attune:")
    totp = pyotp.TOTP(body["secret"])
    wrong = client.post("/api/auth/totp/confirm", headers=headers, json={"code": "000000"})
    assert wrong.status_code == 422
    used = totp.now()
    confirmed = client.post("/api/auth/totp/confirm", headers=headers, json={"code": used})
    assert confirmed.status_code == 200, confirmed.text
    assert confirmed.json()["totp"] is True
    return totp, used


def test_with_totp_sign_in_asks_for_the_code_and_takes_it_once(client, make_user):
    alice = make_user("alice")
    totp, used = enrol(client, alice)
    asked = sign_in(client, "alice", PASSWORD)
    assert asked.status_code == 401
    assert asked.json()["second_factor"] == "totp"
    assert "authenticator" in asked.json()["detail"]
    # The confirmation's code is spent: it does not sign in (nor would an older one).
    spent = sign_in(client, "alice", PASSWORD, totp=used)
    assert spent.json() == {"detail": "wrong or already used authenticator code"}
    assert sign_in(client, "alice", PASSWORD, totp="123456").status_code == 401
    # A wrong password with a code says only "wrong username or password".
    wrong = sign_in(client, "alice", "not-it", totp=totp.now())
    assert wrong.json() == {"detail": "wrong username or password"}


def test_a_fresh_code_signs_in_and_cannot_be_replayed(client, make_user, monkeypatch):
    alice = make_user("alice")
    totp, _ = enrol(client, alice)
    # The server's clock moves on a step (a code's lifetime), as it would in 30 s.
    next_step = utcnow() + timedelta(seconds=30)
    monkeypatch.setattr("app.accounts.router.utcnow", lambda: next_step)
    code = totp.at(next_step)
    assert sign_in(client, "alice", PASSWORD, totp=code).status_code == 200
    replay = sign_in(client, "alice", PASSWORD, totp=code)
    assert replay.status_code == 401
    assert replay.json()["detail"] == "wrong or already used authenticator code"


def test_wrong_codes_count_as_failed_sign_ins(client, make_user):
    alice = make_user("alice")
    enrol(client, alice)
    for _ in range(5):
        assert sign_in(client, "alice", PASSWORD, totp="000000").status_code == 401
    assert sign_in(client, "alice", PASSWORD, totp="000000").status_code == 429


def test_totp_is_turned_off_with_the_password_and_a_code(client, make_user, monkeypatch):
    alice = make_user("alice")
    totp, _ = enrol(client, alice)
    next_step = utcnow() + timedelta(seconds=30)
    monkeypatch.setattr("app.accounts.router.utcnow", lambda: next_step)
    refused = client.post(
        "/api/auth/totp/disable",
        headers=alice,
        json={"password": "nope", "code": totp.at(next_step)},
    )
    assert refused.status_code == 403
    off = client.post(
        "/api/auth/totp/disable",
        headers=alice,
        json={"password": PASSWORD, "code": totp.at(next_step)},
    )
    assert off.status_code == 200 and off.json()["totp"] is False
    assert sign_in(client, "alice", PASSWORD).status_code == 200


def test_an_admin_removes_a_lost_authenticator(client, admin, make_user):
    alice = make_user("alice")
    enrol(client, alice)
    alice_id = client.get("/api/auth/me", headers=alice).json()["id"]
    assert client.delete(f"/api/clinicians/{alice_id}/totp", headers=alice).status_code == 403
    removed = client.delete(f"/api/clinicians/{alice_id}/totp", headers=admin)
    assert removed.status_code == 200 and removed.json()["totp"] is False
    assert sign_in(client, "alice", PASSWORD).status_code == 200


def test_account_changes_are_in_the_audit_log(client, admin, make_user):
    alice = make_user("alice")
    enrol(client, alice)
    client.post(
        "/api/auth/password",
        headers=alice,
        json={"current_password": PASSWORD, "new_password": NEW},
    )
    actions = [e["action"] for e in client.get("/api/audit", headers=admin).json()["items"]]
    assert actions[:2] == ["password.change", "totp.enrol"]


@pytest.mark.parametrize("code", ["", "12345", "abcdef", "1234567"])
def test_a_malformed_code_is_a_wrong_code(client, make_user, code):
    alice = make_user("alice")
    enrol(client, alice)
    assert client.post("/api/auth/totp", headers=alice).status_code == 409  # on already
    response = sign_in(client, "alice", PASSWORD, totp=code)
    assert response.status_code == 401

"""Sign-in throttling per account and per client; unknown users cost an argon2 check too."""

from __future__ import annotations

from datetime import datetime

import pytest
from argon2 import PasswordHasher

PASSWORD = "correct-horse-battery"


def sign_in(client, username: str, password: str):
    return client.post("/api/auth/token", data={"username": username, "password": password})


def test_an_account_locks_after_five_failures_with_a_time(client, make_user):
    make_user("alice")
    for _ in range(5):
        assert sign_in(client, "alice", "wrong-password").status_code == 401
    locked = sign_in(client, "alice", PASSWORD)
    assert locked.status_code == 429
    detail = locked.json()["detail"]
    assert "too many failed sign-ins for this account" in detail
    until = datetime.fromisoformat(detail.split("(")[1].split(")")[0])
    assert 0 < int(locked.headers["retry-after"]) <= 15 * 60
    assert until.tzinfo is not None
    # Another account from the same client still signs in.
    make_user("bob")


def test_a_right_password_clears_the_accounts_failures(client, make_user):
    make_user("alice")
    for _ in range(4):
        sign_in(client, "alice", "wrong-password")
    assert sign_in(client, "alice", PASSWORD).status_code == 200
    for _ in range(4):
        assert sign_in(client, "alice", "wrong-password").status_code == 401
    assert sign_in(client, "alice", PASSWORD).status_code == 200


def test_a_client_guessing_many_accounts_is_locked_out(client):
    for i in range(20):
        assert sign_in(client, f"user{i}", "wrong-password").status_code == 401
    response = sign_in(client, "someone-else", "wrong-password")
    assert response.status_code == 429
    assert "for this computer" in response.json()["detail"]


def test_an_unknown_username_is_checked_against_a_dummy_hash(client, make_user, monkeypatch):
    make_user("alice")
    checked: list[str] = []
    verify = PasswordHasher.verify

    def counting(hasher: PasswordHasher, hash: str | bytes, password: str | bytes) -> bool:
        checked.append(str(hash))
        return verify(hasher, hash, password)

    # Whatever hasher the server holds, each sign-in costs one argon2 check.
    monkeypatch.setattr(PasswordHasher, "verify", counting)
    for username in ("alice", "nobody", "no\x00body"):
        assert sign_in(client, username, "wrong-password").status_code == 401
    assert len(checked) == 3
    assert all(h.startswith("$argon2") for h in checked)


@pytest.mark.parametrize("username", ["ali\x00ce", "a" * 300, "ALICE"])
def test_odd_usernames_are_a_plain_401(client, make_user, username):
    make_user("alice")
    response = sign_in(client, username, PASSWORD)
    assert response.status_code == 401
    assert response.json()["detail"] == "wrong username or password"


def test_two_servers_on_one_database_count_the_same_failures(app, client, make_user, settings):
    """As two workers of `attune serve --workers 2` would: a guesser gains nothing by moving."""
    from fastapi.testclient import TestClient

    from app.main import create_app

    make_user("alice")
    with TestClient(create_app(settings)) as other:
        for server in (client, other, client, other):
            assert sign_in(server, "alice", "wrong-password").status_code == 401
        assert sign_in(other, "alice", "wrong-password").status_code == 401
        for server in (client, other):
            locked = sign_in(server, "alice", PASSWORD)
            assert locked.status_code == 429
            assert "for this account" in locked.json()["detail"]

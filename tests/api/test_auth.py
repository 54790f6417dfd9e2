"""Signing in and out, the sign-in cookie, and the admin-only clinician accounts."""

from __future__ import annotations

from datetime import datetime, timedelta

import pytest
from sqlalchemy import func, select

from app.accounts import service
from app.accounts.models import AccessToken
from app.api.deps import TOKEN_COOKIE
from app.db import utcnow

PASSWORD = "correct-horse-battery"  # what make_user in tests/conftest.py gives every account


def sign_in(client, username: str, password: str = PASSWORD):
    return client.post("/api/auth/token", data={"username": username, "password": password})


def token_count(app) -> int:
    with app.state.sessionmaker() as db:
        return db.scalar(select(func.count()).select_from(AccessToken))


def test_sign_in_gives_a_bearer_token_that_works_as_header(client, make_user):
    make_user("alice")
    response = sign_in(client, "alice")
    assert response.status_code == 200
    body = response.json()
    assert body["token_type"] == "bearer"
    expires_at = datetime.fromisoformat(body["expires_at"])
    # The test settings keep the default 12-hour sign-in.
    assert abs(expires_at - (utcnow() + timedelta(hours=12))) < timedelta(minutes=1)
    client.cookies.clear()
    me = client.get("/api/auth/me", headers={"Authorization": f"Bearer {body['access_token']}"})
    assert me.status_code == 200
    assert me.json()["username"] == "alice"


def test_sign_in_sets_an_httponly_strict_cookie_that_works_alone(client, make_user):
    make_user("alice", role="admin")
    response = sign_in(client, "alice")
    cookie = response.headers["set-cookie"]
    assert cookie.startswith(f"{TOKEN_COOKIE}={response.json()['access_token']};")
    assert "HttpOnly" in cookie
    assert "SameSite=strict" in cookie
    assert "Max-Age=43200" in cookie
    # The test settings turn cookie_secure off; the default is on.
    assert "Secure" not in cookie
    # No Authorization header: the cookie alone signs the request in.
    me = client.get("/api/auth/me")
    assert me.status_code == 200
    assert set(me.json()) == {"id", "username", "role", "totp"}
    assert me.json()["role"] == "admin"


def test_cookie_secure_marks_the_cookie_secure(client, make_user, settings):
    from fastapi.testclient import TestClient

    from app.main import create_app

    make_user("alice")
    secure_app = create_app(settings.model_copy(update={"cookie_secure": True}))
    with TestClient(secure_app) as secure_client:
        response = sign_in(secure_client, "alice")
    assert response.status_code == 200
    assert "Secure" in response.headers["set-cookie"]


def test_the_header_wins_over_the_cookie(client, make_user):
    alice = make_user("alice")
    make_user("bob")  # leaves bob's cookie in the client
    assert client.get("/api/auth/me").json()["username"] == "bob"
    assert client.get("/api/auth/me", headers=alice).json()["username"] == "alice"


@pytest.mark.parametrize(
    ("username", "password"),
    [("alice", "wrong-password"), ("nobody", PASSWORD), ("ALICE", PASSWORD)],
)
def test_wrong_credentials_are_401(client, make_user, username, password):
    make_user("alice")
    client.cookies.clear()
    response = sign_in(client, username, password)
    assert response.status_code == 401
    assert response.json()["detail"] == "wrong username or password"
    assert response.headers["www-authenticate"] == "Bearer"
    assert TOKEN_COOKIE not in response.cookies


def test_an_expired_token_is_401(app, client, make_user):
    make_user("alice")
    client.cookies.clear()
    with app.state.sessionmaker() as db, db.begin():
        token, _, _ = service.sign_in(
            db, username="alice", password=PASSWORD, now=utcnow() - timedelta(hours=13), hours=12
        )
    response = client.get("/api/auth/me", headers={"Authorization": f"Bearer {token}"})
    assert response.status_code == 401
    assert "expired" in response.json()["detail"]
    client.cookies.set(TOKEN_COOKIE, token)
    assert client.get("/api/auth/me").status_code == 401


def test_a_made_up_token_is_401(client):
    response = client.get("/api/auth/me", headers={"Authorization": "Bearer not-a-token"})
    assert response.status_code == 401
    assert "not valid" in response.json()["detail"]


def test_logout_revokes_the_token_and_clears_the_cookie(app, client, make_user):
    alice = make_user("alice")
    before = token_count(app)
    response = client.post("/api/auth/logout", headers=alice)
    assert response.status_code == 204
    assert response.content == b""
    cookie = response.headers["set-cookie"]
    assert cookie.startswith(f'{TOKEN_COOKIE}="";') or cookie.startswith(f"{TOKEN_COOKIE}=;")
    assert "Max-Age=0" in cookie
    assert token_count(app) == before - 1
    assert client.get("/api/auth/me", headers=alice).status_code == 401


def test_logout_with_the_cookie_revokes_that_token(client, make_user):
    make_user("alice")
    token = client.cookies[TOKEN_COOKIE]
    assert client.post("/api/auth/logout", headers={"X-Attune-CSRF": "1"}).status_code == 204
    assert TOKEN_COOKIE not in client.cookies
    again = client.get("/api/auth/me", headers={"Authorization": f"Bearer {token}"})
    assert again.status_code == 401


def test_logout_leaves_other_sign_ins_working(client, make_user):
    first = make_user("alice")
    second = sign_in(client, "alice").json()["access_token"]
    assert client.post("/api/auth/logout", headers=first).status_code == 204
    me = client.get("/api/auth/me", headers={"Authorization": f"Bearer {second}"})
    assert me.status_code == 200


SIGNED_IN_ENDPOINTS = [
    ("post", "/api/auth/logout"),
    ("get", "/api/auth/me"),
    ("get", "/api/clinicians"),
    ("post", "/api/clinicians"),
    ("post", "/api/clinicians/1/password"),
    ("delete", "/api/clinicians/1/totp"),
    ("post", "/api/auth/password"),
    ("post", "/api/auth/totp"),
    ("post", "/api/auth/totp/confirm"),
    ("post", "/api/auth/totp/disable"),
    ("get", "/api/patients"),
    ("post", "/api/patients"),
    ("get", "/api/patients/1"),
    ("get", "/api/instruments"),
    ("post", "/api/patients/1/intake"),
    ("get", "/api/patients/1/intakes"),
]


@pytest.mark.parametrize(("method", "path"), SIGNED_IN_ENDPOINTS)
def test_every_endpoint_needs_sign_in(client, method, path):
    response = client.request(method, path, json={})
    assert response.status_code == 401
    assert response.json()["detail"].startswith("sign in first")
    assert response.headers["www-authenticate"] == "Bearer"


def test_admin_creates_a_clinician_who_can_sign_in(client, admin):
    response = client.post(
        "/api/clinicians",
        headers=admin,
        json={"username": "dr.lee", "password": "a-long-password", "role": "clinician"},
    )
    assert response.status_code == 201
    body = response.json()
    assert set(body) == {"id", "username", "role", "created_at", "totp"}
    assert body["username"] == "dr.lee"
    assert body["role"] == "clinician"
    assert "a-long-password" not in response.text
    assert sign_in(client, "dr.lee", "a-long-password").status_code == 200


def test_role_defaults_to_clinician(client, admin):
    response = client.post(
        "/api/clinicians", headers=admin, json={"username": "dr.lee", "password": "a-long-password"}
    )
    assert response.status_code == 201
    assert response.json()["role"] == "clinician"


def test_admin_lists_clinicians_without_passwords(client, admin, alice):
    response = client.get("/api/clinicians", headers=admin)
    assert response.status_code == 200
    assert [c["username"] for c in response.json()] == ["root", "alice"]
    assert "password" not in response.text
    assert "hash" not in response.text


def test_a_clinician_cannot_manage_accounts(client, alice):
    body = {"username": "dr.lee", "password": "a-long-password", "role": "admin"}
    created = client.post("/api/clinicians", headers=alice, json=body)
    assert created.status_code == 403
    assert created.json()["detail"] == "only an admin can create clinicians"
    listed = client.get("/api/clinicians", headers=alice)
    assert listed.status_code == 403
    assert listed.json()["detail"] == "only an admin can list clinicians"
    assert sign_in(client, "dr.lee", "a-long-password").status_code == 401


def test_a_clinician_gets_403_before_any_validation_detail(client, alice):
    response = client.post("/api/clinicians", headers=alice, json={"nonsense": True})
    assert response.status_code == 403


def test_a_taken_username_is_409(client, admin, alice):
    response = client.post(
        "/api/clinicians",
        headers=admin,
        json={"username": "alice", "password": "a-long-password", "role": "clinician"},
    )
    assert response.status_code == 409
    assert "alice" in response.json()["detail"]


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"username": "dr.lee", "password": "a-long-password", "role": "owner"}, "role"),
        ({"username": "dr.lee", "password": "a-long-password", "extra": 1}, "extra"),
        ({"username": "dr.lee"}, "password"),
        ({"username": "Dr Lee", "password": "a-long-password"}, "username"),
        ({"username": "dr.lee", "password": "short"}, "password"),
    ],
)
def test_bad_clinician_input_is_422_naming_the_field(client, admin, body, field):
    response = client.post("/api/clinicians", headers=admin, json=body)
    assert response.status_code == 422
    assert field in response.json()["detail"]


def test_the_openapi_schema_documents_these_endpoints(client):
    schema = client.get("/openapi.json").json()
    ours = {"accounts", "patients", "intake"}
    operations = [
        (path, operation)
        for path, methods in schema["paths"].items()
        for operation in methods.values()
        if ours & set(operation.get("tags", []))
    ]
    assert len(operations) == len(SIGNED_IN_ENDPOINTS) + 1  # and the token endpoint
    for path, operation in operations:
        assert operation.get("summary") and operation.get("description"), path
    names = [
        "TokenRead", "MeRead", "ClinicianCreate", "ClinicianRead", "PatientCreate",
        "PatientRead", "InstrumentRead", "IntakeCreate", "IntakeRead", "FlagRead",
    ]  # fmt: skip
    for name in names:
        for field, spec in schema["components"]["schemas"][name]["properties"].items():
            assert spec.get("description"), f"{name}.{field}"

"""Who may use each route: every route of the API, for every role, in one table.

A new route fails test_every_route_has_a_row_and_a_rule until it has a rule (a dependency
from its domain's auth.py) and a row in ROLE_MATRIX below. Each route is called as each of
WHO with a valid request, against a fresh session in the state the route needs, and the
answer's class must be the table's: OK (2xx), 401, 403 (refused by role, whatever the id)
or 404 (not theirs, answered exactly as for an id that does not exist).
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient
from sqlalchemy import text

from app.accounts import service as accounts
from app.api.unit_of_work import api_routes as all_routes
from app.approach import figures
from app.db import make_engine, utcnow
from app.main import create_app
from app.models import Base
from app.settings import Settings

OK = "2xx"
BACKENDS = ["sqlite", *(["postgresql"] if os.environ.get("ATTUNE_TEST_DATABASE_URL") else [])]

# Who asks, in the columns' order: an admin; the clinician whose patient and session it is;
# another clinician; a researcher; no one; a device holding the session's token (the scale's,
# or the robot's or motion capture's where the route is theirs), sent as a bearer token.
WHO = ("admin", "owner", "other", "researcher", "anonymous", "device")

# A new route: its row here, its valid request in CALLS below (the session state it needs,
# its body, its device), and the same row in docs/security.md's table (a test compares them).
# fmt: off
ROLE_MATRIX: dict[str, tuple[str | int, ...]] = {
    #                                                       admin owner other research anon device
    # accounts (app/accounts/auth.py)
    "POST /api/auth/token":                                 (OK,  OK,   OK,   OK,   OK,  OK),
    "POST /api/auth/logout":                                (OK,  OK,   OK,   OK,   401, 401),
    "GET /api/auth/me":                                     (OK,  OK,   OK,   OK,   401, 401),
    "POST /api/clinicians":                                 (OK,  403,  403,  403,  401, 401),
    "GET /api/clinicians":                                  (OK,  403,  403,  403,  401, 401),
    "POST /api/clinicians/{clinician_id}/password":         (OK,  403,  403,  403,  401, 401),
    "DELETE /api/clinicians/{clinician_id}/totp":           (OK,  403,  403,  403,  401, 401),
    "POST /api/auth/password":                              (OK,  OK,   OK,   OK,   401, 401),
    "POST /api/auth/totp":                                  (OK,  OK,   OK,   OK,   401, 401),
    # confirming or turning off an authenticator needs a code of the user's own phone: a
    # malformed one shows the rule let them through (422) where anyone else gets a 401
    "POST /api/auth/totp/confirm":                          (422, 422,  422,  422,  401, 401),
    "POST /api/auth/totp/disable":                          (422, 422,  422,  422,  401, 401),
    # audit (app/audit/auth.py, an admin's)
    "GET /api/audit":                                       (OK,  403,  403,  403,  401, 401),
    "GET /api/audit/verify":                                (OK,  403,  403,  403,  401, 401),
    # patients (app/patients/auth.py)
    "POST /api/patients":                                   (OK,  OK,   OK,   403,  401, 401),
    "GET /api/patients":                                    (OK,  OK,   OK,   403,  401, 401),
    "GET /api/patients/{patient_id}":                       (OK,  OK,   404,  403,  401, 401),
    # intake (app/intake/auth.py)
    "GET /api/instruments":                                 (OK,  OK,   OK,   OK,   401, 401),
    "POST /api/patients/{patient_id}/intake":               (OK,  OK,   404,  403,  401, 401),
    "GET /api/patients/{patient_id}/intakes":               (OK,  OK,   404,  403,  401, 401),
    # sessions (app/sessions/auth.py)
    "GET /api/event-types":                                 (OK,  OK,   OK,   OK,   401, 401),
    "GET /api/protocols":                                   (OK,  OK,   OK,   OK,   401, 401),
    "GET /api/learners":                                    (OK,  OK,   OK,   OK,   401, 401),
    "POST /api/sessions":                                   (OK,  OK,   404,  403,  401, 401),
    "GET /api/sessions":                                    (OK,  OK,   OK,   403,  401, 401),
    "GET /api/priors":                                      (OK,  OK,   404,  403,  401, 401),
    "GET /api/sessions/{session_id}":                       (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/start":                (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/pause":                (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/resume":               (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/freeze":               (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/unfreeze":             (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/stop":                 (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/abort":                (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/override":             (OK,  OK,   404,  403,  401, 401),
    "DELETE /api/sessions/{session_id}/override":           (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/notes":                (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/survey":               (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/clock":                (OK,  OK,   404,  403,  401, 401),
    "GET /api/sessions/{session_id}/events":                (OK,  OK,   404,  403,  401, 401),
    "GET /api/sessions/{session_id}/stream":                (OK,  OK,   404,  403,  401, 401),
    "GET /api/sessions/{session_id}/timeline":              (OK,  OK,   404,  403,  401, 401),
    "GET /api/sessions/{session_id}/verify":                (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/archive":              (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/unarchive":            (OK,  OK,   404,  403,  401, 401),
    "GET /api/sessions/{session_id}/held-events":           (OK,  OK,   404,  403,  401, 401),
    "POST /api/sessions/{session_id}/held-events/{event_id}/accept":  (OK, OK, 404, 403, 401, 401),
    "POST /api/sessions/{session_id}/held-events/{event_id}/discard": (OK, OK, 404, 403, 401, 401),
    "POST /api/sessions/{session_id}/device-tokens/{device}":   (OK, OK, 404, 403, 401, 401),
    "DELETE /api/sessions/{session_id}/device-tokens/{device}": (OK, OK, 404, 403, 401, 401),
    # sessions: the devices' routes (a sign-in is not the device's token: 403, as a wrong one)
    "POST /api/sessions/{session_id}/exercise-events":      (403, 403,  403,  403,  401, OK),
    "POST /api/sessions/{session_id}/scale-health":         (403, 403,  403,  403,  401, OK),
    "POST /api/sessions/{session_id}/held-events":          (403, 403,  403,  403,  401, OK),
    "POST /api/sessions/{session_id}/robot-status":         (403, 403,  403,  403,  401, OK),
    "POST /api/sessions/{session_id}/pose-samples":         (403, 403,  403,  403,  401, OK),
    "POST /api/sessions/{session_id}/mocap-health":         (403, 403,  403,  403,  401, OK),
    "POST /api/sessions/{session_id}/held-frames":          (403, 403,  403,  403,  401, OK),
    "GET /api/sessions/{session_id}/held-frames":           (403, 403,  403,  403,  401, OK),
    "GET /api/sessions/{session_id}/robot-command":         (OK,  OK,   404,  403,  401, OK),
    # reports (app/reports/auth.py)
    "GET /api/report-formats":                              (OK,  OK,   OK,   OK,   401, 401),
    "GET /api/sessions/{session_id}/report":                (OK,  OK,   404,  403,  401, 401),
    "GET /api/exports":                                     (OK,  OK,   OK,   403,  401, 401),
    "GET /api/studies/export":                              (OK,  OK,   OK,   OK,   401, 401),
    "GET /api/studies/participants":                        (OK,  OK,   OK,   OK,   401, 401),
    "GET /api/studies/sessions/{session_id}":               (OK,  OK,   404,  OK,   401, 401),
    # approach (app/approach/auth.py)
    "GET /api/approach/runs":                               (OK,  OK,   OK,   403,  401, 401),
    "POST /api/approach/runs":                              (OK,  OK,   OK,   403,  401, 401),
    "GET /api/approach/runs/{run_id}":                      (OK,  OK,   404,  403,  401, 401),
    "GET /api/approach/runs/{run_id}/figures/{name}":       (OK,  OK,   404,  403,  401, 401),
    "GET /api/approach/patients/{patient_id}":              (OK,  OK,   404,  403,  401, 401),
    "POST /api/approach/patients/{patient_id}/runs":        (OK,  OK,   404,  403,  401, 401),
    # no sign-in (app/accounts/auth.py: Anyone)
    "GET /api/time":                                        (OK,  OK,   OK,   OK,   OK,  OK),
    "GET /api/health":                                      (OK,  OK,   OK,   OK,   OK,  OK),
}
# fmt: on

PASSWORD = "correct-horse-battery"
SHORT = {"session_minutes": 1, "window_seconds": 30, "seed": 7}
START = "2025-03-03T09:00:00+00:00"
LATER = "2025-03-03T09:00:10+00:00"
ENDS = "2025-03-03T09:01:00+00:00"
LEVELS = {"style": 1, "distance": 1, "speed": 1}


@dataclass
class Call:
    """A valid request to a route: the state it needs, its body or query, its device."""

    state: str | None = None  # a fresh session in this state (prepare below), or none
    json: Callable[[dict[str, Any]], Any] | None = None
    params: Callable[[dict[str, Any]], Any] | None = None
    form: Callable[[dict[str, Any]], Any] | None = None
    device: str = "scale"


n = itertools.count()
EVENT = {"id": "e1", "occurred_at": LATER, "count": 1}
HELD = {**EVENT, "id": "h1", "weight_grams": 6.2, "reason": "late"}
STILL = {"x": 0, "y": 0, "heading": 0}
POSE = {"t": LATER, "human": STILL, "robot": {"x": 1000, "y": 0, "heading": 3.14}}
FRAMES = {"id": "m1", "occurred_at": LATER, "last_at": LATER, "frames": 30, "reason": "late"}
EPI = {"instrument": "epi", "scores": {"E": 5, "N": 8, "L": 2}}
GRID = {"experiment": "grid", "scenario": "S1", "agents": 1, "steps": 5}
PLAN = {"agents": 1, "episodes": 1, "episode_steps": 1}
SESSION = "/api/sessions/{session_id}"
SECRET = {"password": PASSWORD}
TAPUS = {"protocol": "tapus-exp1"}


def body(value: Any) -> Callable[[dict[str, Any]], Any]:
    return lambda ids: value


# fmt: off
CALLS: dict[str, Call] = {
    "POST /api/auth/token": Call(form=body({"username": "owner", "password": PASSWORD})),
    "POST /api/clinicians": Call(json=lambda ids: {"username": f"new{next(n)}", **SECRET}),
    "POST /api/patients": Call(json=lambda ids: {"code": f"NEW-{next(n)}"}),
    "POST /api/patients/{patient_id}/intake": Call(json=body(EPI)),
    "POST /api/sessions": Call(json=lambda ids: {"patient_id": ids["patient_id"], **TAPUS}),
    "GET /api/priors": Call(params=lambda ids: {"patient_id": ids["patient_id"], **TAPUS}),
    f"GET {SESSION}": Call("created"),
    f"POST {SESSION}/start": Call("created", json=body({"at": START})),
    f"POST {SESSION}/pause": Call("running", json=body({"at": LATER})),
    f"POST {SESSION}/resume": Call("paused", json=body({"at": LATER})),
    f"POST {SESSION}/freeze": Call("running", json=body({"at": LATER})),
    f"POST {SESSION}/unfreeze": Call("frozen", json=body({"at": LATER})),
    f"POST {SESSION}/stop": Call("running", json=body({"at": LATER})),
    f"POST {SESSION}/abort": Call("running", json=body({"at": LATER})),
    f"POST {SESSION}/override": Call("running", json=body({"parameters": {"style": 2}})),
    f"DELETE {SESSION}/override": Call("overridden"),
    f"POST {SESSION}/notes": Call("running", json=body({"text": "tired"})),
    f"POST {SESSION}/survey": Call("finished", json=body({"preferred": LEVELS})),
    f"POST {SESSION}/clock": Call("running", json=body({"now": LATER})),
    f"GET {SESSION}/events": Call("running"),
    f"GET {SESSION}/stream": Call("running"),
    f"GET {SESSION}/timeline": Call("running"),
    f"GET {SESSION}/verify": Call("running"),
    f"POST {SESSION}/archive": Call("created"),
    f"POST {SESSION}/unarchive": Call("archived"),
    "POST /api/clinicians/{clinician_id}/password": Call(json=body(SECRET)),
    "POST /api/auth/password": Call(
        json=body({"current_password": PASSWORD, "new_password": PASSWORD})),
    "POST /api/auth/totp/confirm": Call(json=body({"code": "0" * 17})),
    "POST /api/auth/totp/disable": Call(json=body({"password": PASSWORD})),
    f"POST {SESSION}/device-tokens/{{device}}": Call("running"),
    f"DELETE {SESSION}/device-tokens/{{device}}": Call("running"),
    f"GET {SESSION}/held-events": Call("held"),
    f"POST {SESSION}/held-events/{{event_id}}/accept": Call("held"),
    f"POST {SESSION}/held-events/{{event_id}}/discard": Call("held"),
    f"POST {SESSION}/exercise-events": Call("running", json=body({"events": [EVENT]})),
    f"POST {SESSION}/scale-health": Call("running", json=body({"status": "ok"})),
    f"POST {SESSION}/held-events": Call("running", json=body({"events": [HELD]})),
    f"POST {SESSION}/robot-status": Call(
        "running", json=body({"command_version": 0, "healthy": True}), device="robot"),
    f"POST {SESSION}/pose-samples": Call(
        "mocap", json=body({"batch_id": "b1", "samples": [POSE]}), device="mocap"),
    f"POST {SESSION}/mocap-health": Call("mocap", json=body({"status": "ok"}), device="mocap"),
    f"POST {SESSION}/held-frames": Call("mocap", json=body({"batches": [FRAMES]}), device="mocap"),
    f"GET {SESSION}/held-frames": Call("mocap", device="mocap"),
    f"GET {SESSION}/robot-command": Call("running", device="robot"),
    f"GET {SESSION}/report": Call("finished", params=body({"format": "json"})),
    "GET /api/studies/sessions/{session_id}": Call("finished"),
    "POST /api/approach/runs": Call(json=body(GRID)),
    "GET /api/approach/runs/{run_id}": Call("plan"),
    "GET /api/approach/runs/{run_id}/figures/{name}": Call("plan"),
    "GET /api/approach/patients/{patient_id}": Call("finished"),
    "POST /api/approach/patients/{patient_id}/runs": Call("finished", json=body(PLAN)),
}
# fmt: on


def api_routes(app) -> dict[str, APIRoute]:
    """Every API route as "METHOD /path", however the routers were included."""
    return {
        f"{method} {path}": route
        for path, route in all_routes(app.routes)
        if path.startswith("/api/")
        for method in route.methods
    }


def rule_modules(dependant) -> set[str]:
    """The modules of every dependency a route runs."""
    found = set()
    for sub in dependant.dependencies:
        found.add(getattr(sub.call, "__module__", ""))
        found |= rule_modules(sub)
    return found


def test_every_route_has_a_row_and_a_rule(clinic):
    routes = api_routes(clinic.app)
    assert sorted(set(routes) - set(ROLE_MATRIX)) == [], "routes without a row in ROLE_MATRIX"
    assert sorted(set(ROLE_MATRIX) - set(routes)) == [], "rows of routes that do not exist"
    without = [
        key
        for key, route in routes.items()
        if not any(
            m.startswith("app.") and m.endswith(".auth") for m in rule_modules(route.dependant)
        )
    ]
    assert without == [], "routes whose rule is not a dependency from their domain's auth.py"
    assert set(CALLS) <= set(ROLE_MATRIX)


def test_the_documented_table_is_this_one():
    """docs/security.md ("who may do what") shows every row, with the same answers."""
    doc = (Path(__file__).resolve().parents[2] / "docs" / "security.md").read_text()
    shown = {}
    for line in doc.splitlines():
        if match := re.match(r"^\| `([A-Z]+ /api/[^`]+)` \|(.*)\|$", line):
            cells = [c.strip() for c in match[2].split("|")][: len(WHO)]
            shown[match[1]] = tuple(OK if c == "yes" else int(c) for c in cells)
    assert shown == ROLE_MATRIX


@dataclass
class Clinic:
    """The accounts, the owner's patient, and fresh sessions in the states routes need."""

    app: Any
    client: TestClient
    patient_id: int = 0
    other_id: int = 0
    base: dict[str, Any] = field(default_factory=dict)
    plan: dict[str, Any] = field(default_factory=dict)

    def sign_in(self, who: str) -> dict[str, str]:
        """A new sign-in token of ``who``'s own (a route may revoke the one it is given)."""
        with self.app.state.sessionmaker() as db, db.begin():
            token, *_ = accounts.sign_in(db, username=who, password=PASSWORD, now=utcnow(), hours=1)
        return {"Authorization": f"Bearer {token}"}

    def ask(self, method: str, path: str, expect: int, **kwargs: Any) -> Any:
        # A fresh sign-in each time: a password change or reset ends the owner's others.
        response = self.client.request(method, path, headers=self.sign_in("owner"), **kwargs)
        assert response.status_code == expect, (method, path, response.text)
        return response.json() if response.content else None

    def session(self, protocol: str = "tapus-exp1") -> dict[str, Any]:
        body = {"patient_id": self.patient_id, "protocol": protocol, "learner": "pgrl"}
        body |= {"clock": "simulated", "settings": SHORT}
        return self.ask("POST", "/api/sessions", 201, json=body)

    def prepare(self, state: str | None) -> dict[str, Any]:
        """The ids a route's path takes, for a fresh session in ``state``."""
        if state is None:
            return {**self.base, "patient_id": self.patient_id, "clinician_id": self.other_id}
        if state == "plan" and self.plan:
            return self.plan  # only read: one plan serves every route that reads one
        created = self.session("mitsunaga-proxemics" if state == "mocap" else "tapus-exp1")
        url = f"/api/sessions/{created['id']}"
        if state != "created" and state != "archived":
            self.ask("POST", f"{url}/start", 200, json={"at": START})
        steps = {
            "paused": [("POST", "/pause", {"at": LATER})],
            "frozen": [("POST", "/freeze", {"at": LATER})],
            "overridden": [("POST", "/override", {"parameters": {"style": 2}})],
            "finished": [("POST", "/clock", {"now": ENDS})],
            "plan": [("POST", "/clock", {"now": ENDS})],
            "archived": [("POST", "/archive", None)],
        }
        for method, suffix, body in steps.get(state, []):
            self.ask(method, url + suffix, 200, json=body)
        if state == "held":
            scale = {"Authorization": f"Bearer {created['scale_token']}"}
            events = {"events": [HELD]}
            response = self.client.post(f"{url}/held-events", headers=scale, json=events)
            assert response.status_code == 200, response.text
        ids = {"session_id": created["id"], "patient_id": self.patient_id, "event_id": "h1"}
        ids |= {"clinician_id": self.other_id, "device": "robot"}
        ids |= {f"{d}_token": created[f"{d}_token"] for d in ("scale", "robot", "mocap")}
        if state == "plan":
            plans = f"/api/approach/patients/{self.patient_id}/runs"
            run = self.ask("POST", plans, 202, json=PLAN)
            self.app.state.approach_runs.wait()
            done = self.ask("GET", f"/api/approach/runs/{run['id']}", 200)
            ids |= {"run_id": run["id"], "name": next(iter(done["figures"].values()))}
            self.plan = ids
        return ids

    def setup(self) -> None:
        with self.app.state.sessionmaker() as db, db.begin():
            for username, role in (
                ("root", "admin"),
                ("owner", "clinician"),
                ("other", "clinician"),
                ("reader", "researcher"),
            ):
                made = accounts.create_clinician(
                    db, username=username, password=PASSWORD, role=role
                )
                if username == "other":
                    self.other_id = made.id
        self.patient_id = self.ask("POST", "/api/patients", 201, json={"code": "P-0001"})["id"]
        self.ask("POST", f"/api/patients/{self.patient_id}/intake", 201, json=EPI)
        self.base = self.prepare("running")


USERNAMES = {"admin": "root", "owner": "owner", "other": "other", "researcher": "reader"}


def answer_class(status: int) -> str | int:
    return OK if 200 <= status < 300 else status


def ask_as(clinic: Clinic, who: str, method: str, path: str, call: Call, ids: dict) -> int:
    if who == "anonymous":
        headers = {}
    elif who == "device":
        token = ids.get(f"{call.device}_token") or ids["scale_token"]
        headers = {"Authorization": f"Bearer {token}"}
    else:
        headers = clinic.sign_in(USERNAMES[who])
    url = path.format(**ids)
    kwargs: dict[str, Any] = {}
    if call.json:
        kwargs["json"] = call.json(ids)
    if call.params:
        kwargs["params"] = call.params(ids)
    if call.form:
        kwargs["data"] = call.form(ids)
    clinic.client.cookies.clear()  # the header alone says who asks
    if path.endswith("/stream"):
        with clinic.client.stream(method, url, headers=headers, **kwargs) as response:
            status = response.status_code
            if 200 <= status < 300:  # signing out ends the stream, which would never end
                clinic.client.post("/api/auth/logout", headers=headers)
                for _ in response.iter_lines():
                    pass
        return status
    status = clinic.client.request(method, url, headers=headers, **kwargs).status_code
    runs = getattr(clinic.app.state, "approach_runs", None)
    if runs is not None:
        runs.wait()  # one run at a time: the next asker's would be a 409
    return status


@pytest.fixture(scope="module", params=BACKENDS)
def clinic(request, tmp_path_factory, quick_password_hashing) -> Iterator[Clinic]:
    """One clinic for every route of a backend: each call makes the fresh session it needs."""
    data = tmp_path_factory.mktemp("roles")
    if request.param == "sqlite":
        shutil.copy(request.getfixturevalue("sqlite_template"), data / "attune.db")
        url = f"sqlite:///{data / 'attune.db'}"
    else:
        url = request.getfixturevalue("postgres_migrated")
        engine = make_engine(url)
        with engine.begin() as connection:
            tables = ", ".join(t.name for t in Base.metadata.sorted_tables)
            connection.execute(text(f"TRUNCATE {tables} RESTART IDENTITY CASCADE"))
        engine.dispose()
    settings = Settings(_env_file=None, database_url=url, data_dir=data, cookie_secure=False)
    with TestClient(create_app(settings)) as client, pytest.MonkeyPatch.context() as patch:
        made = Clinic(client.app, client)
        made.setup()
        made.prepare("plan")  # the one run whose figures a route reads, drawn for real
        # The other runs' figures are never read: a second of matplotlib each, for nothing.
        patch.setattr(figures, "grid_figures", lambda *_: {})
        patch.setattr(figures, "train_figures", lambda *_: {})
        yield made


@pytest.mark.parametrize("route", list(ROLE_MATRIX))
def test_each_role_gets_the_answer_the_table_gives(clinic, route):
    method, path = route.split(" ", 1)
    call = CALLS.get(route, Call())
    ids = clinic.prepare(call.state)
    got = {}
    for who in WHO:
        got[who] = answer_class(ask_as(clinic, who, method, path, call, ids))
        if method != "GET" and got[who] == OK:
            # The write changed the session: the next asker gets a fresh one in the state.
            ids = clinic.prepare(call.state)
    assert got == dict(zip(WHO, ROLE_MATRIX[route], strict=True))

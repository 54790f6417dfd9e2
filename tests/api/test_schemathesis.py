"""The OpenAPI schema, fuzzed signed in: no input gives a 5xx, every answer's status code is
documented and its body matches the schema.

Each operation is called as its real users call it: a clinician's bearer token, a device's
own token on the device endpoints, path ids naming a real patient and a running session (made
afresh for each operation, so one operation's abort does not starve the next).
"""

from __future__ import annotations

import schemathesis
from conftest import bearer
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    response_schema_conformance,
    status_code_conformance,
)

from app.api.deps import TOKEN_COOKIE

# Few examples per operation: the run takes seconds to a minute on the shared machine.
EXAMPLES = 4
CHECKS = [not_a_server_error, status_code_conformance, response_schema_conformance]
# The device each device endpoint takes a token of (the rest take a clinician's).
DEVICES = {
    "exercise-events": "scale",
    "scale-health": "scale",
    "held-events": "scale",
    "robot-status": "robot",
    "robot-command": "robot",
    "pose-samples": "mocap",
}
# Operations that end or change the caller's own sign-in get an account of their own; the
# clinicians' accounts are an admin's.
OWN_ACCOUNT = ("/api/auth/",)
ADMIN = ("/api/clinicians",)


def device_of(operation) -> str | None:
    if operation.method.upper() == "GET" and operation.path.endswith("/held-events"):
        return None  # the clinician's list of held events
    return DEVICES.get(operation.path.rsplit("/", 1)[-1])


def fuzz(operation, session, patient: int, token: dict[str, str]):
    """A hypothesis test calling ``operation`` as its user, on ``session`` and ``patient``."""
    ids = {"session_id": session.id, "patient_id": patient}

    @given(case=operation.as_strategy())
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
        database=None,
    )
    def check(case) -> None:
        if case.path_parameters:
            case.path_parameters.update({k: v for k, v in ids.items() if k in case.path_parameters})
        case.headers = {**(case.headers or {}), **token}
        case.call_and_validate(checks=CHECKS)

    return check


def test_no_input_gives_a_server_error(client, alice, admin, make_user, make_patient, make_session):
    client.cookies.delete(TOKEN_COOKIE)
    app = client.app
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    patient = make_patient("P-FUZZ")
    failures = []
    for number, result in enumerate(schema.get_all_operations()):
        operation = result.ok()
        if operation.path.endswith("/stream"):
            continue  # signed in, a stream never ends: tests/api/test_live_sessions.py has it
        device = device_of(operation)
        protocol = "mitsunaga-proxemics" if device == "mocap" else "tapus-exp1"
        session = make_session(patient, protocol=protocol, learner="pgrl", clock="simulated")
        session.control("start", at=session.at(0))
        signed_in = alice
        if operation.path.startswith(OWN_ACCOUNT):
            signed_in = make_user(f"fuzz{number}")
        elif operation.path.startswith(ADMIN):
            signed_in = admin
        token = bearer(session.created[f"{device}_token"]) if device else signed_in

        try:
            fuzz(operation, session, patient, token)()
        except (Exception, BaseExceptionGroup) as exc:  # every operation's failure, then all
            failures.append(f"{operation.label}: {str(exc)[:600]}")
    assert not failures, f"{len(failures)} operations failed:\n\n" + "\n\n".join(failures)

"""The OpenAPI schema, fuzzed: no input gives a 5xx, and every answer matches the schema.

Known gap (issue 9): most generated requests still answer 401 (schemathesis supplies its own
bearer value for the OAuth2 scheme), so signed-in paths are fuzzed only thinly.
"""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance

from app.api.deps import TOKEN_COOKIE

# Few examples per operation: the run takes seconds to a minute on the shared machine.
EXAMPLES = 4


def test_no_input_gives_a_server_error(app, client, alice, running):
    client.cookies.delete(TOKEN_COOKIE)
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    failures = []
    for result in schema.get_all_operations():
        operation = result.ok()

        @given(case=operation.as_strategy())
        @settings(
            max_examples=EXAMPLES,
            deadline=None,
            derandomize=True,
            suppress_health_check=list(HealthCheck),
            database=None,
        )
        def check(case) -> None:
            case.call_and_validate(
                headers=alice, checks=[not_a_server_error, response_schema_conformance]
            )

        try:
            check()
        except Exception as exc:  # collect every operation's failure, then report them all
            failures.append(f"{operation.label}: {str(exc)[:400]}")
    assert not failures, "\n\n".join(failures)

"""A bounded schemathesis run over the OpenAPI schema of a real backend process:
no 5xx, no response that breaks the schema.  Runs as an admin, so every route
is reachable."""

from __future__ import annotations

import uuid

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance

from tests.conftest import Backend


@pytest.fixture(scope="module")
def server():
    backend = Backend(f"f{uuid.uuid4().hex[:8]}")
    admin = backend.login("admin")
    yield backend, admin.cookies.get("rehab_session")
    backend.close()


@pytest.fixture(scope="module")
def openapi_schema(server):
    backend, _ = server
    # Logging out mid-run would turn every later case into a 401.
    return schemathesis.openapi.from_url(backend.url + "/openapi.json").exclude(path="/api/auth/logout")


def test_no_server_error_and_responses_match_the_schema(server, openapi_schema):
    # Driven by hand (not schemathesis' pytest plugin, which does not load under pytest 9).
    backend, token = server
    headers = {"Authorization": f"Bearer {token}"}
    operations = [result.ok() for result in openapi_schema.get_all_operations()]
    assert len(operations) >= 20
    failures = []
    for operation in operations:

        @given(case=operation.as_strategy())
        # derandomize: the same bounded run every time, so CI is repeatable.
        @settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck), database=None, derandomize=True)
        def check(case):
            # What the issue asks: no 5xx and responses that match their schema.  Not
            # "every schema-valid body is accepted": validators the schema cannot say
            # (a birth date before 1900, min <= max) rightly answer 422.
            # A generous timeout (schemathesis' own is 10 s): a stability map or a design on a
            # machine busy with CPU hogs took longer, and its replay did not ("flaky").
            case.call_and_validate(base_url=backend.url, headers=headers, checks=[not_a_server_error, response_schema_conformance],
                                   timeout=120)

        try:
            check()
        except Exception as exc:  # collect every operation's failure, then report them all
            inner = "; ".join(f"{type(e).__name__}: {str(e)[:400]}" for e in getattr(exc, "exceptions", ()))
            failures.append(f"{operation.method.upper()} {operation.path}: {str(exc)[:500]} [{inner}]")
    assert not failures, "\n".join(failures)

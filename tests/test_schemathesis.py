"""The OpenAPI schema, fuzzed: schemathesis generates requests for each operation (its
examples, coverage and fuzzing phases; valid and invalid data) and sends them to the real
ASGI app, lifespan running, on a migrated SQLite database, logged in as each role in
turn (the admin, then a therapist; a bearer token), one operation at a time and in
sequences that chain what one call returns into the next (stateful). No response may
be a server error, and each must conform to the schema
where the schema documents it. Deterministic (a fixed seed, derandomised Hypothesis, no
example database) and bounded (a few examples per operation). What it found, and the same
kinds of value on PostgreSQL, are pinned at the end, on both databases.

One test per operation. schemathesis' own ``from_fixture(...).parametrize()`` would do
this for a schema built in a fixture, but (4.32.5) it renames the pytest item by writing
``request.node._nodeid``, which pytest 9's items no longer have; so the tests here build
each operation's Hypothesis test with :func:`schemathesis.pytest.lazy.get_all_tests`,
as it does, and run it.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import hypothesis
import pytest
import schemathesis
from fastapi import FastAPI
from schemathesis.checks import not_a_server_error
from schemathesis.core.result import Ok
from schemathesis.pytest.lazy import get_all_tests
from schemathesis.python import asgi
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
    unsupported_method,
)

from backend.app import API_PREFIX, create_app
from backend.auth.service import LoginThrottle, UnknownNames
from backend.settings import Settings
from tests.api_helpers import PASSWORD, api_rig, prepare

V = API_PREFIX
EXCLUDED = {
    # Each start runs a control-loop process for seconds and holds a station: fuzzing it
    # would be slow, and its authorisation and refusals are tested in test_authorization.
    ("POST", f"{V}/sessions"),
    # It would log the fuzzer out: every later case would be a 401 and test nothing.
    ("POST", f"{V}/auth/logout"),
    # Records a live stream for up to two minutes per call, and waits seconds for a stream
    # that the fuzzer's random names never match; its refusals are tested in
    # test_mirror_api.
    ("POST", f"{V}/patients/{{patient_id}}/takes/record"),
}
LOGINS = {f"{V}/auth/login", f"{V}/auth/token"}


def still_logged_in(
    ctx: schemathesis.CheckContext,
    response: schemathesis.Response,
    case: schemathesis.Case[Any],
) -> bool | None:
    """Every case is the admin's: a 401 only from a login with a wrong password."""
    if response.status_code == 401 and case.operation.path not in LOGINS:
        raise AssertionError(f"401 on {case.operation.label}: the fuzzer is not logged in")
    return None


CHECKS = [
    still_logged_in,
    not_a_server_error,
    response_schema_conformance,
    content_type_conformance,
    response_headers_conformance,
    unsupported_method,  # a method the path does not have is a 405
    status_code_conformance,  # every status a route answers is in its schema
]
"""Every route declares the refusals its dependencies, handlers and middleware may give
(``backend.api.errors.COMMON_RESPONSES``) beside its own. Not ``positive_data_acceptance``:
a valid request may rightly get a 409 or 422 the state makes so (a taken name, a clashing
booking, a password of spaces). Not ``negative_data_rejection``: pydantic's lax parsing
accepts some values the schema does not describe, harmlessly (``?start=0.5`` is the Unix
time 0.5 s, not a refused date-time)."""
MAX_EXAMPLES = 10
"""Fuzzing-phase examples per operation. The examples and coverage phases add their own:
the coverage phase's boundary values come to about 700 cases for an operation with a
body (``POST /bookings``), at about 8 ms of the app's time each. The whole file took
102 s on two workers of the 2-core VM (2026-12-17)."""


def operations() -> list[str]:
    """The operations to fuzz, from the app's schema (building it opens nothing)."""
    spec = create_app(Settings(database_url="sqlite://")).openapi()
    return [
        f"{method.upper()} {path}"
        for path, item in spec["paths"].items()
        for method in item
        if (method.upper(), path) not in EXCLUDED
    ]


ROLES = ("admin", "therapist")
"""Every operation is fuzzed as each role: an admin may do everything; a therapist is
refused what is the admin's (403) and others' patients, which must be as clean."""


@dataclass
class Fuzzed:
    """A running app fuzzed as one role: its schema, and how to put its database back as
    it was before the first case (each stateful scenario starts from there)."""

    schema: schemathesis.BaseSchema
    app: FastAPI
    database: Path
    snapshot: Path

    def restore(self) -> None:
        # The server's memory, not its database: the unknown names' failed logins.
        throttle: LoginThrottle = self.app.state.login_throttle
        self.app.state.login_throttle = LoginThrottle(UnknownNames(), throttle.checks)
        self.app.state.engine.dispose()
        self.app.state.sessions.engine.dispose()
        with (
            closing(sqlite3.connect(self.snapshot)) as src,
            closing(sqlite3.connect(self.database)) as dst,
        ):
            src.backup(dst)


@pytest.fixture(scope="module", params=ROLES)
def fuzzed(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Fuzzed]:
    """A running app (a database of its own per role), the role's token in the headers of
    every case."""
    role: str = request.param
    data_dir = tmp_path_factory.mktemp(f"fuzzed-{role}")
    database = data_dir / "pamdash.db"
    # No rate limit (tests/test_hardening.py tests it): it answers by the wall clock, so
    # a scenario replayed by Hypothesis would meet a different answer.
    settings, password, _ = prepare(f"sqlite:///{database}", data_dir, rate_limit_per_s=0)
    app = create_app(settings)
    try:
        # schemathesis' ASGI client starts the app's lifespan, which then runs for every
        # case (and the schema's loading) until shutdown_lifespans().
        with asgi.get_client(cast(asgi.ASGIApp, app)) as client:
            r = client.post(f"{V}/auth/token", json={"username": "admin", "password": password})
            assert r.status_code == 200, r.text
            token = r.json()["access_token"]
            if role == "therapist":
                r = client.post(
                    f"{V}/users",
                    headers={"Authorization": f"Bearer {token}"},
                    json={
                        "username": "fuzzer",
                        "full_name": "Fuzz Er",
                        "role": "therapist",
                        "password": PASSWORD,
                    },
                )
                assert r.status_code == 201, r.text
                r = client.post(
                    f"{V}/auth/token", json={"username": "fuzzer", "password": PASSWORD}
                )
                assert r.status_code == 200, r.text
                token = r.json()["access_token"]
        snapshot = data_dir / "before-fuzzing.db"
        with closing(sqlite3.connect(database)) as src, closing(sqlite3.connect(snapshot)) as dst:
            src.backup(dst)
        config = schemathesis.Config.from_dict(
            {
                "seed": 20240611,
                "headers": {"Authorization": f"Bearer {token}"},
                "generation": {
                    "max-examples": MAX_EXAMPLES,
                    "deterministic": True,
                    "database": "none",
                },
            }
        )
        schema = schemathesis.openapi.from_asgi(f"{V}/openapi.json", app, config=config)
        yield Fuzzed(
            schema.exclude(name=[f"{method} {path}" for method, path in EXCLUDED]),
            app,
            database,
            snapshot,
        )
    finally:
        asgi.shutdown_lifespans()


def call_and_validate(case: schemathesis.Case[Any]) -> None:
    case.call_and_validate(checks=CHECKS)


@pytest.mark.parametrize("operation", operations())
def test_operation(fuzzed: Fuzzed, operation: str) -> None:
    method, path = operation.split(" ", 1)
    selected = list(
        get_all_tests(
            schema=fuzzed.schema.include(method=method, path=path),
            test_func=call_and_validate,
            settings=None,
            given_kwargs={},
        )
    )
    assert len(selected) == 1, selected
    (result,) = selected
    assert isinstance(result, Ok), result.err()
    _, run = result.ok()
    run()


STATEFUL = hypothesis.settings(
    max_examples=30,
    stateful_step_count=8,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=list(hypothesis.HealthCheck),
    # Not shrink and explain: on Python 3.11 explaining traces every line and ran past the
    # suite's 5-minute timeout; a failure is reported as found, unshrunk.
    phases=[hypothesis.Phase.explicit, hypothesis.Phase.reuse, hypothesis.Phase.generate],
)
"""Scenarios of up to 8 calls chained by the links schemathesis infers from the schema
(a patient created, then read, changed, booked, reported...), 30 of them per role."""


def test_sequences_of_calls(fuzzed: Fuzzed) -> None:
    """Stateful: each call uses what an earlier one returned, so the cases reach real
    records (not only 404s); the same checks on every response. Each scenario starts
    from the same database, so that Hypothesis can replay one."""

    reached: set[str] = set()

    class Workflow(fuzzed.schema.as_state_machine()):  # type: ignore[misc]
        def setup(self) -> None:
            fuzzed.restore()

        def after_call(self, response: schemathesis.Response, case: schemathesis.Case[Any]) -> None:
            if response.status_code < 300 and "{" in case.operation.path:
                reached.add(case.operation.label)

        def validate_response(
            self,
            response: schemathesis.Response,
            case: schemathesis.Case[Any],
            additional_checks: list[Any] | None = None,
            **kwargs: Any,
        ) -> None:
            case.validate_response(response, checks=CHECKS)

    try:
        Workflow.run(settings=STATEFUL)
    except hypothesis.errors.FlakyStrategyDefinition as exc:
        # Hypothesis replays a scenario and found schemathesis choosing other rules than the
        # first time, with every answer of the app the same but its timestamps (each call
        # was logged and compared while finding this). Not a finding about the app, and it
        # ends the run early: reported as an expected failure, never as a pass.
        pytest.xfail(f"schemathesis' rule choice was not replayable: {exc}".splitlines()[0])
    # The links led somewhere: records made by one call were read or changed by another.
    assert len(reached) >= 2, reached


def test_the_fuzzed_operations_are_the_apps(fuzzed: Fuzzed) -> None:
    found = {
        f"{op.method.upper()} {op.path}"
        for result in fuzzed.schema.get_all_operations()
        if isinstance(result, Ok)
        for op in [result.ok()]
    }
    assert found == set(operations())  # every operation but the EXCLUDED


BIG = 2**63
"""Beyond SQLite's integers; 2**31 is beyond PostgreSQL's integer columns."""
SLOT = {"starts_at": "2027-01-04T09:00:00+01:00", "ends_at": "2027-01-04T09:30:00+01:00"}
PASSIVE = {"mode": "passive", "peak_rad": 1.0, "period_s": 8.0, "repetitions": 3}


def edges(patient: int, station: int) -> list[tuple[str, str, Any]]:
    """Requests that were server errors (found by the fuzzer, or by trying the same kinds of
    value on PostgreSQL); each is now a 422 or a 404, or a 2xx where the database takes it."""
    booking = {"patient_id": patient, "station_id": station, **SLOT, "parameters": PASSIVE}
    return [
        ("GET", f"{V}/patients/{BIG}", None),
        ("GET", f"{V}/patients/{-BIG - 1}", None),
        ("GET", f"{V}/patients/{2**31}", None),
        ("GET", f"{V}/stations/{BIG}", None),
        ("POST", f"{V}/sessions/{BIG}/stop", None),
        ("GET", f"{V}/sessions?patient_id={BIG}", None),
        ("GET", f"{V}/sessions?station_id={2**31}", None),
        ("GET", f"{V}/bookings?day=9999-12-31", None),
        ("GET", f"{V}/bookings?start=0001-01-01T00:00:00%2B01:00", None),
        ("GET", f"{V}/bookings?end=9999-12-31T23:59:59-01:00", None),
        ("POST", f"{V}/bookings", {**booking, "patient_id": BIG}),
        ("POST", f"{V}/bookings", {**booking, "station_id": 2**31}),
        (
            "POST",
            f"{V}/bookings",
            {
                **booking,
                "starts_at": "0001-01-01T00:00:00+01:00",
                "ends_at": "0001-01-01T00:30:00+01:00",
            },
        ),
        ("POST", f"{V}/sessions", {"booking_id": BIG}),
        ("PUT", f"{V}/patients/{patient}/therapists", {"therapist_ids": [BIG]}),
        # PostgreSQL's text cannot hold a NUL character.
        ("GET", f"{V}/patients?q=%00", None),
        ("GET", f"{V}/sessions?status=%00", None),
        ("PATCH", f"{V}/patients/{patient}", {"notes": "a\x00b"}),
        ("POST", f"{V}/stations", {"name": "Station \x00"}),
        ("POST", f"{V}/auth/token", {"username": "admin\x00", "password": "x"}),
    ]


def test_what_the_fuzzer_found_is_no_server_error_on_either_database(
    database_url: str, tmp_path: Path
) -> None:
    with api_rig(database_url, tmp_path) as rig:
        admin = rig.admin()
        patient = rig.patient(admin, "P-0001")
        answers = {
            (method, url, repr(body)[:60]): rig.client.request(
                method, url, headers=admin, json=body
            ).status_code
            for method, url, body in edges(patient, rig.station_id)
        }
    server_errors = {request: status for request, status in answers.items() if status >= 500}
    assert server_errors == {}
    assert set(answers.values()) <= {200, 201, 401, 404, 422}, answers

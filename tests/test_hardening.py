"""Hardening (issue 13): what a client sends cannot break the server, nor show it what is
not its own. One test per defect of the issue; each failed on the main of 2026-12-17."""

from __future__ import annotations

import asyncio
import json
import os
import re
import socket
import sqlite3
import statistics
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import pytest
import websockets
from fhir.resources.R4B.codeableconcept import CodeableConcept
from hypothesis import given
from hypothesis import strategies as st
from sqlalchemy import func, select
from sqlalchemy.orm import Session
from viser import __version__ as viser_version

from backend.app import create_app
from backend.auth.service import CHECK_NICENESS, PasswordChecks, hash_password
from backend.patients.schemas import RECORD_TEXT_PATTERN
from backend.storage.database import make_engine
from backend.storage.models import AuditEntry
from tests.api_helpers import PASSWORD, ApiRig, api_rig, prepare
from tests.live_server import running

PASSIVE = {"mode": "passive", "peak_rad": 1.0, "period_s": 8.0, "repetitions": 3}


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[ApiRig]:
    with api_rig(f"sqlite:///{tmp_path / 'pamdash.db'}", tmp_path) as r:
        yield r


def _json_operations(rig: ApiRig) -> list[tuple[str, str]]:
    schema = rig.client.get("/api/v1/openapi.json").json()
    return [
        (method.upper(), re.sub(r"\{[^}]+\}", "1", path))
        for path, item in schema["paths"].items()
        for method, op in item.items()
        if "application/json" in op.get("requestBody", {}).get("content", {})
    ]


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_nan_and_infinity_are_a_422_that_encodes_on_every_json_endpoint(
    rig: ApiRig, literal: str
) -> None:
    """Defect 2: ``{"username": NaN}`` gave a 500 (the 422 could not encode the NaN)."""
    admin = rig.admin()
    operations = _json_operations(rig)
    assert len(operations) >= 9
    for method, path in operations:
        r = rig.client.request(
            method,
            path,
            headers={**admin, "Content-Type": "application/json"},
            content=f'{{"username": {literal}, "password": "x", "peak_rad": {literal}}}',
        )
        assert r.status_code == 422, (method, path, r.status_code, r.text)
        (error,) = json.loads(r.text)["detail"]
        assert error["type"] == "json_invalid" and literal in error["msg"], (path, error)


@pytest.mark.parametrize(
    "change", [{"password": "another long enough password"}, {"active": False}, {"role": "admin"}]
)
def test_a_new_password_role_or_deactivation_ends_every_login(
    rig: ApiRig, change: dict[str, object]
) -> None:
    """Defect 9: a password change kept the old logins valid."""
    user_id, bearer = rig.therapist("t.nine")
    cookie = rig.login("t.nine", PASSWORD)  # a browser's login too
    assert rig.client.get("/api/v1/auth/me", headers=bearer).status_code == 200
    r = rig.client.patch(f"/api/v1/users/{user_id}", headers=rig.admin(), json=change)
    assert r.status_code == 200, r.text
    assert rig.client.get("/api/v1/auth/me", headers=bearer).status_code == 401
    assert rig.client.get("/api/v1/auth/me", headers=cookie).status_code == 401
    rig.client.cookies.clear()


def test_an_admin_changing_their_own_password_keeps_only_that_login(rig: ApiRig) -> None:
    this, other = rig.admin(), rig.admin()
    me = rig.client.get("/api/v1/auth/me", headers=this).json()["user"]["id"]
    new = {"password": "the admin's new long password"}
    assert rig.client.patch(f"/api/v1/users/{me}", headers=this, json=new).status_code == 200
    assert rig.client.get("/api/v1/auth/me", headers=this).status_code == 200
    assert rig.client.get("/api/v1/auth/me", headers=other).status_code == 401


def _booking(rig: ApiRig, headers: dict[str, str], patient: int) -> int:
    r = rig.client.post(
        "/api/v1/bookings",
        headers=headers,
        json={
            "patient_id": patient,
            "station_id": rig.station_id,
            "starts_at": "2030-06-02T09:00:00Z",
            "ends_at": "2030-06-02T09:30:00Z",
            "parameters": PASSIVE,
        },
    )
    assert r.status_code == 201, r.text
    booking: int = r.json()["id"]
    return booking


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"ends_at": "2030-06-02T19:30:00Z"}, "a booking lasts at most 4 hours"),
        ({"ends_at": "2030-06-02T08:30:00Z"}, "ends_at must be after starts_at"),
    ],
)
def test_a_reschedule_keeps_the_slot_rules_as_a_422(
    rig: ApiRig, change: dict[str, str], message: str
) -> None:
    """Defect 10: PATCH with only ``ends_at`` skipped the 4-hour limit, and an end before
    the start was a 409."""
    _, headers = rig.therapist("t.ten")
    booking = _booking(rig, headers, rig.patient(headers, "P-TEN"))
    r = rig.client.patch(f"/api/v1/bookings/{booking}", headers=headers, json=change)
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["msg"] == message
    after = rig.client.get(f"/api/v1/bookings/{booking}", headers=headers).json()
    assert (after["starts_at"], after["ends_at"]) == (
        "2030-06-02T09:00:00Z",
        "2030-06-02T09:30:00Z",
    )


@pytest.mark.realtime
def test_live_websocket_refusals_arrive_as_their_close_codes(tmp_path: Path) -> None:
    """Defect 12: through a real server the refusals were an HTTP 403 at the handshake,
    so the dashboard never saw 4401/4403/4404 and retried."""
    settings, admin_password, _ = prepare(f"sqlite:///{tmp_path / 'p.db'}", tmp_path)
    with running(create_app(settings)) as base, httpx.Client(base_url=base) as http:
        login = {"username": "admin", "password": admin_password}
        token = http.post("/api/v1/auth/token", json=login).json()["access_token"]
        admin = {"Authorization": f"Bearer {token}"}

        async def close_code(run_id: int, headers: dict[str, str]) -> int | None:
            url = base.replace("http", "ws") + f"/api/v1/sessions/{run_id}/live"
            async with websockets.connect(url, additional_headers=headers) as ws:
                with pytest.raises(websockets.ConnectionClosed) as closed:
                    await asyncio.wait_for(ws.recv(), 10.0)
            return None if closed.value.rcvd is None else closed.value.rcvd.code

        assert asyncio.run(close_code(1, {})) == 4401
        assert asyncio.run(close_code(999, admin)) == 4404


@pytest.mark.parametrize("path", ["report.pdf", "statistics", "fhir"])
def test_a_report_window_is_at_most_two_years(rig: ApiRig, path: str) -> None:
    """Defect 13: ``?start=0`` (1970) made a report over 56 years, 11 s of a worker."""
    patient = rig.patient(rig.admin(), "P-THIRTEEN")
    url = f"/api/v1/patients/{patient}/{path}"
    r = rig.client.get(url, headers=rig.admin(), params={"start": 0, "end": "2026-12-17"})
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["loc"] == ["query", "start"]
    assert "at most 732 days" in r.json()["detail"][0]["msg"]
    r = rig.client.get(url, headers=rig.admin(), params={"start": "2025-01-01"})
    assert r.status_code == 200, r.text


ROM = {"flexion_rad": [1.5, 1.6, 1.7, 1.6, 1.5], "extension_rad": [0.3] * 5}


@pytest.mark.parametrize("source", ["", " ", "goniometer\n", " leading", "trailing "])
def test_an_empty_or_malformed_record_text_is_refused(rig: ApiRig, source: str) -> None:
    """Defect 3: ``"source": ""`` was stored (201), and the patient's FHIR export failed
    from then on (500)."""
    admin = rig.admin()
    patient = rig.patient(admin, "P-THREE")
    url = f"/api/v1/patients/{patient}/range-of-motion"
    r = rig.client.post(url, headers=admin, json={**ROM, "source": source})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "source"], r.text
    assert rig.client.get(url, headers=admin).json() == []
    assert rig.client.get(f"/api/v1/patients/{patient}/fhir", headers=admin).status_code == 200


@given(st.from_regex(RECORD_TEXT_PATTERN, fullmatch=True))
def test_every_valid_record_text_is_a_valid_fhir_string(text: str) -> None:
    """The pattern the API checks is one FHIR accepts: no record text can break an export."""
    CodeableConcept.model_validate({"text": text})


def test_a_record_entered_in_error_can_be_retracted_and_the_audit_keeps_it(
    rig: ApiRig, tmp_path: Path
) -> None:
    """Defect 3: no API removed a wrong record. Retracting one deletes it; the audit row
    names who, and what it said; another patient's record is not reachable by id."""
    admin = rig.admin()
    patient, other = rig.patient(admin, "P-RETRACT"), rig.patient(admin, "P-OTHER")
    base = f"/api/v1/patients/{patient}"
    wrong = rig.client.post(
        f"{base}/range-of-motion", headers=admin, json={**ROM, "source": "glove, passive"}
    ).json()
    right = rig.client.post(f"{base}/range-of-motion", headers=admin, json=ROM).json()
    r = rig.client.delete(f"/api/v1/patients/{other}/range-of-motion/{wrong['id']}", headers=admin)
    assert r.status_code == 404
    r = rig.client.delete(f"{base}/range-of-motion/{wrong['id']}", headers=admin)
    assert r.status_code == 204, r.text
    assert [x["id"] for x in rig.client.get(f"{base}/range-of-motion", headers=admin).json()] == [
        right["id"]
    ]
    assert (
        rig.client.delete(f"{base}/range-of-motion/{wrong['id']}", headers=admin).status_code == 404
    )
    with sqlite3.connect(tmp_path / "pamdash.db") as db:
        (detail,) = db.execute(
            "SELECT detail FROM audit_log WHERE action = 'delete' AND resource = 'range_of_motion'"
        ).fetchone()
    assert f"range-of-motion {wrong['id']} retracted" in detail and "'glove, passive'" in detail


@pytest.mark.realtime
def test_conflicts_and_listings_show_another_therapists_data_only_as_existing(
    rig: ApiRig,
) -> None:
    """Defect 8: a clash answered B with A's booking (patient, parameters), a taken code
    with A's patient's id, and ``/stations`` showed everyone each run's id and status."""
    c = rig.client
    _, a = rig.therapist("t.a")
    _, b = rig.therapist("t.b")
    pa, pb = rig.patient(a, "P-A"), rig.patient(b, "P-B")
    _booking(rig, a, pa)
    r = c.post(
        "/api/v1/bookings",
        headers=b,
        json={
            "patient_id": pb,
            "station_id": rig.station_id,
            "starts_at": "2030-06-02T09:10:00Z",
            "ends_at": "2030-06-02T09:20:00Z",
            "parameters": PASSIVE,
        },
    )
    assert r.status_code == 409
    assert r.json()["detail"] == {
        "message": "the station is already booked at that time, by another therapist",
        "clashing_booking": None,
    }
    taken = {"code": "P-A", "affected_side": "left", "finger_lengths_mm": [60] * 5}
    r = c.post("/api/v1/patients", headers=b, json=taken)
    assert r.status_code == 409 and r.json()["detail"]["patient_id"] is None
    r = c.post(
        "/api/v1/sessions",
        headers=a,
        json={"patient_id": pa, "station_id": rig.station_id, "parameters": PASSIVE},
    )
    assert r.status_code == 201, r.text
    run_id = r.json()["id"]
    try:
        (seen_by_b,) = c.get("/api/v1/stations", headers=b).json()
        (seen_by_a,) = c.get("/api/v1/stations", headers=a).json()
        assert (seen_by_b["run_id"], seen_by_b["run_status"]) == (None, "busy")
        assert (seen_by_a["run_id"], seen_by_a["run_status"]) == (run_id, "running")
    finally:
        c.post(f"/api/v1/sessions/{run_id}/stop", headers=a)


@pytest.mark.alone  # its timing failed beside another test worker (pytest -n 2)
@pytest.mark.slow
def test_parallel_wrong_logins_are_all_counted_and_unknown_names_locked_alike(
    database_url: str, tmp_path: Path
) -> None:
    """Defect 4: 20 parallel wrong logins counted as one failure (a lost update), so 100
    passwords were tried before the lock; unknown names were never locked; a locked
    account answered in 5 ms against 280 ms for a checked password."""
    # Checks in parallel, so that the count itself is raced (the default gate would queue them).
    settings, admin_password, _ = prepare(
        database_url, tmp_path, password_check_workers=10, password_check_queue=10
    )
    with running(create_app(settings)) as base, httpx.Client(base_url=base, timeout=60) as http:

        def token(username: str, password: str) -> httpx.Response:
            return http.post(
                "/api/v1/auth/token", json={"username": username, "password": password}
            )

        admin = {"Authorization": f"Bearer {token('admin', admin_password).json()['access_token']}"}
        body = {"username": "t.four", "full_name": "T", "role": "therapist", "password": PASSWORD}
        assert http.post("/api/v1/users", headers=admin, json=body).status_code == 201
        with ThreadPoolExecutor(10) as pool:
            statuses = list(
                pool.map(lambda k: token("t.four", f"wrong guess {k:04d}").status_code, range(10))
            )
        assert sorted(set(statuses)) == [401, 429] and statuses.count(401) <= 5, statuses
        assert token("t.four", PASSWORD).status_code == 429  # locked, the right password too
        engine = make_engine(database_url)
        with Session(engine) as db:
            wrong = AuditEntry.detail.startswith("wrong password")
            checked = db.scalar(select(func.count()).where(AuditEntry.username == "t.four", wrong))
        engine.dispose()
        assert checked == statuses.count(401) <= 5

        unknown = [token("nobody.here", "some guess").status_code for _ in range(6)]
        assert unknown == [401] * 5 + [429]

        def took(username: str, password: str) -> float:
            t0 = time.perf_counter()
            token(username, password)
            return time.perf_counter() - t0

        checked_s = statistics.median(took("admin", "wrong password!") for _ in range(3))
        locked_s = statistics.median(took("t.four", PASSWORD) for _ in range(3))
        unknown_s = statistics.median(took("nobody.here", "x") for _ in range(3))
        assert locked_s > 0.5 * checked_s and unknown_s > 0.5 * checked_s, (
            checked_s,
            locked_s,
            unknown_s,
        )


def test_a_flood_of_logins_is_refused_with_retry_after_not_queued_without_end(
    tmp_path: Path,
) -> None:
    """Defect 5: 80 simultaneous bogus logins took the server from 552 MB to 3.1 GB (one
    argon2 check of 64 MiB each, all at once). Now one check runs, one waits, the rest
    are refused at once."""
    settings, _, _ = prepare(
        f"sqlite:///{tmp_path / 'p.db'}", tmp_path, password_check_workers=1, password_check_queue=1
    )
    with (
        running(create_app(settings)) as base,
        httpx.Client(base_url=base, timeout=60) as http,
        ThreadPoolExecutor(8) as pool,
    ):
        answers = list(
            pool.map(
                lambda k: http.post(
                    "/api/v1/auth/token", json={"username": f"bogus{k}", "password": "guess"}
                ),
                range(8),
            )
        )
    refused = [r for r in answers if r.status_code == 503]
    assert 1 <= len(refused) <= 6 and all(r.headers["Retry-After"] == "1" for r in refused)
    assert {r.status_code for r in answers} == {401, 503}


def test_password_checks_run_on_threads_nicer_than_the_server() -> None:
    """Defect 5 (the flood beside a session): each bogus login costs ~0.3 s of a core, on
    two cores; the checks run at a lower CPU priority, so the session's telemetry and stop
    keep theirs."""
    checks = PasswordChecks(workers=1, queue=0)
    with checks.slot():
        assert checks.verify(hash_password("a long enough password"), "a long enough password")
        assert not checks.verify(hash_password("a long enough password"), "a guess")
    threads = [t for t in threading.enumerate() if t.name.startswith("password-check")]
    ours = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert threads
    for thread in threads:
        assert thread.native_id is not None
        niceness = os.getpriority(os.PRIO_PROCESS, thread.native_id)
        assert niceness == min(19, ours + CHECK_NICENESS), (thread.name, niceness)


def _raw(base: str, head: str, timeout_s: float = 2.0) -> str:
    """Send only a request's head (its Content-Length promising a body never sent) and
    read the answer: a server that waits for the body answers nothing within the time."""
    host, port = base.removeprefix("http://").split(":")
    with socket.create_connection((host, int(port)), timeout=timeout_s) as conn:
        conn.sendall(head.encode())
        return conn.recv(65536).decode(errors="replace")


def test_bodies_are_refused_before_they_are_read(tmp_path: Path) -> None:
    """Defect 5: bodies were read and parsed before the login check, without a size
    limit (three 40 MB JSON arrays stalled telemetry for seconds; a 100 MB body was
    answered 401 after 1.6 s)."""
    settings, admin_password, _ = prepare(f"sqlite:///{tmp_path / 'p.db'}", tmp_path)
    with running(create_app(settings)) as base, httpx.Client(base_url=base) as http:
        login = {"username": "admin", "password": admin_password}
        token = http.post("/api/v1/auth/token", json=login).json()["access_token"]

        def head(path: str, length: int, auth: str = "") -> str:
            return (
                f"POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                f"{auth}Content-Length: {length}\r\n\r\n"
            )

        anonymous = _raw(base, head("/api/v1/patients", 60_000))  # within the limit
        assert anonymous.startswith("HTTP/1.1 401"), anonymous
        huge = _raw(base, head("/api/v1/patients", 100_000_000))
        assert huge.startswith("HTTP/1.1 401"), huge
        bearer = f"Authorization: Bearer {token}\r\n"
        too_big = _raw(base, head("/api/v1/patients", 10_000_000, bearer))
        assert too_big.startswith("HTTP/1.1 413"), too_big
        upload = _raw(base, head("/api/v1/patients/1/takes", 60_000_000, bearer))
        assert upload.startswith("HTTP/1.1 413"), upload
        for refused in (anonymous, huge, too_big, upload):  # closed, not drained
            assert "connection: close" in refused.lower(), refused
        # within the limits, as before
        r = http.post(
            "/api/v1/patients",
            headers={"Authorization": f"Bearer {token}"},
            json={"code": "P-FIVE", "affected_side": "left", "finger_lengths_mm": [60.0] * 5},
        )
        assert r.status_code == 201, r.text


@pytest.mark.realtime
def test_a_client_beyond_its_rate_is_answered_429_but_never_an_emergency_stop(
    tmp_path: Path,
) -> None:
    """Defect 6: 100 GET/s from viewers exhausted the pool (503s, 154 s p50) and the
    session paused; now each address has a share, and excess is a 429 at once."""
    settings, _, station = prepare(
        f"sqlite:///{tmp_path / 'p.db'}", tmp_path, rate_limit_per_s=5.0, rate_limit_burst=5
    )
    with running(create_app(settings)) as base, httpx.Client(base_url=base) as http:
        statuses = [http.get("/api/v1/health").status_code for _ in range(12)]
        assert statuses[:5] == [200] * 5 and 429 in statuses
        limited = http.get("/api/v1/health")
        assert limited.status_code == 429 and int(limited.headers["Retry-After"]) >= 1
        stops = [
            http.post(f"/api/v1/stations/{station}/emergency-stop").status_code for _ in range(10)
        ]
        assert stops == [401] * 10  # answered (not logged in), never rate-limited
        time.sleep(1.0)
        assert http.get("/api/v1/health").status_code == 200  # the bucket refills


@pytest.mark.realtime
def test_the_3d_hand_is_authorised_again_when_another_patients_session_starts(
    rig: ApiRig,
) -> None:
    """Defect 7: therapist B opened the 3D hand of an idle station; A started a session
    there; B received A's patient's pose (282 messages in 6 s), unaudited."""
    c = rig.client
    _, a = rig.therapist("t.seven.a")
    _, b = rig.therapist("t.seven.b")
    patient = rig.patient(a, "P-SEVEN")
    url = f"/api/v1/stations/{rig.station_id}/view"
    with c.websocket_connect(url, headers=dict(b), subprotocols=[f"viser-v{viser_version}"]) as ws:
        assert ws.receive()["type"] == "websocket.send"  # an idle station: nothing to hide
        start = {"patient_id": patient, "station_id": rig.station_id, "parameters": PASSIVE}
        r = c.post("/api/v1/sessions", headers=a, json=start)
        assert r.status_code == 201, r.text
        try:
            deadline = time.monotonic() + 20.0
            message = ws.receive()
            while message["type"] != "websocket.close" and time.monotonic() < deadline:
                message = ws.receive()
            assert message == {
                "type": "websocket.close",
                "code": 4403,
                "reason": "not authorised any more",
            }
        finally:
            c.post(f"/api/v1/sessions/{r.json()['id']}/stop", headers=a)
    with sqlite3.connect(rig.settings.data_dir / "pamdash.db") as db:
        denied = db.execute(
            "SELECT count(*) FROM audit_log WHERE username = 't.seven.b' AND action = 'denied' "
            "AND resource = 'hand_view' AND patient_id = ?",
            (patient,),
        ).fetchone()[0]
    assert denied == 1


def test_failed_logins_are_audited_and_the_api_docs_are_not_fetched_from_elsewhere(
    rig: ApiRig,
) -> None:
    """Defect 14: failed logins were not audited, and ``/api/v1/docs`` loaded Swagger UI
    from a CDN that the app's own CSP blocked (a blank page). The docs are off; the schema
    is served (docs/api.md says why there is no page)."""
    rig.therapist("t.fourteen")
    for username in ("t.fourteen", "nobody.here"):
        r = rig.client.post(
            "/api/v1/auth/token", json={"username": username, "password": "not the password"}
        )
        assert r.status_code == 401, r.text
    engine = make_engine(rig.settings.resolved_database_url())
    with Session(engine) as db:
        rows = db.execute(
            select(AuditEntry.username, AuditEntry.detail)
            .where(AuditEntry.action == "denied", AuditEntry.resource == "login")
            .order_by(AuditEntry.id)
        ).all()
    engine.dispose()
    assert [tuple(row) for row in rows] == [
        ("t.fourteen", "wrong password or disabled (1 in a row)"),
        ("-", "unknown username"),
    ]
    for page in ("/api/v1/docs", "/api/v1/redoc"):
        r = rig.client.get(page)
        assert r.status_code == 404 and "cdn" not in r.text.lower(), (page, r.text[:200])
    assert rig.client.get("/api/v1/openapi.json").status_code == 200

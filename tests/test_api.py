"""The REST API through the real ASGI app, on SQLite and PostgreSQL: patients,
scheduling with clashes, accounts, bad input as 422/404/409, never a 500."""

from __future__ import annotations

import time
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

from backend.storage.database import make_engine
from backend.storage.recorder import start_run
from tests.api_helpers import ApiRig, api_rig

SLOT = {"starts_at": "2026-12-15T09:00:00+01:00", "ends_at": "2026-12-15T09:30:00+01:00"}
PASSIVE = {"mode": "passive", "peak_rad": 1.0, "period_s": 8.0, "repetitions": 3}


@pytest.fixture
def rig(database_url: str, tmp_path: Path) -> Iterator[ApiRig]:
    with api_rig(database_url, tmp_path) as r:
        yield r


def test_patients_crud_range_of_motion_and_calibration(rig: ApiRig) -> None:
    _, t = rig.therapist("t.one")
    c = rig.client
    pid = rig.patient(t, "P-0001")
    got = c.get(f"/api/v1/patients/{pid}", headers=t).json()
    assert got["code"] == "P-0001" and got["range_of_motion"] is None
    r = c.patch(f"/api/v1/patients/{pid}", headers=t, json={"affected_side": "left"})
    assert r.status_code == 200 and r.json()["affected_side"] == "left"
    rom = {"flexion_rad": [1.5, 1.6, 1.7, 1.6, 1.5], "extension_rad": [0.3] * 5}
    assert c.post(f"/api/v1/patients/{pid}/range-of-motion", headers=t, json=rom).status_code == 201
    assert (
        c.get(f"/api/v1/patients/{pid}", headers=t).json()["range_of_motion"]["flexion_rad"]
        == (rom["flexion_rad"])
    )
    cal = {"fingers": [{"coefficients": [-1.0, 0.001], "raw_min": 0, "raw_max": 4000}] * 5}
    assert c.post(f"/api/v1/patients/{pid}/calibrations", headers=t, json=cal).status_code == 201
    assert len(c.get(f"/api/v1/patients/{pid}/calibrations", headers=t).json()) == 1
    listed = c.get("/api/v1/patients", headers=t, params={"q": "0001"}).json()
    assert [p["id"] for p in listed] == [pid]


def test_bad_input_names_the_field_and_unknown_ids_are_404(rig: ApiRig) -> None:
    _, t = rig.therapist("t.one")
    c = rig.client
    r = c.post(
        "/api/v1/patients",
        headers=t,
        json={"code": "P", "affected_side": "up", "finger_lengths_mm": [60] * 4},
    )
    assert r.status_code == 422
    fields = {tuple(e["loc"]) for e in r.json()["detail"]}
    assert ("body", "code") in fields and ("body", "affected_side") in fields
    assert ("body", "finger_lengths_mm") in fields
    assert c.get("/api/v1/patients/999", headers=t).status_code == 404
    assert c.get("/api/v1/sessions/999", headers=t).status_code == 404
    assert c.post("/api/v1/bookings/999/cancel", headers=t).status_code == 404
    pid = rig.patient(t, "P-0002")
    r = c.post(
        "/api/v1/patients",
        headers=t,
        json={"code": "P-0002", "affected_side": "left", "finger_lengths_mm": [60] * 5},
    )
    assert r.status_code == 409 and r.json()["detail"]["patient_id"] == pid


def test_double_booking_a_station_or_a_patient_is_409_with_the_clash(rig: ApiRig) -> None:
    _, t = rig.therapist("t.one")
    c = rig.client
    p1, p2 = rig.patient(t, "P-0001"), rig.patient(t, "P-0002")
    first = c.post(
        "/api/v1/bookings",
        headers=t,
        json={"patient_id": p1, "station_id": rig.station_id, **SLOT, "parameters": PASSIVE},
    )
    assert first.status_code == 201, first.text
    clash = c.post(
        "/api/v1/bookings",
        headers=t,
        json={
            "patient_id": p2,
            "station_id": rig.station_id,
            "starts_at": "2026-12-15T09:15:00+01:00",
            "ends_at": "2026-12-15T09:45:00+01:00",
            "parameters": PASSIVE,
        },
    )
    assert clash.status_code == 409
    assert clash.json()["detail"]["clashing_booking"]["id"] == first.json()["id"]
    assert "station" in clash.json()["detail"]["message"]
    st2 = c.post("/api/v1/stations", headers=rig.admin(), json={"name": "Station 2"}).json()["id"]
    same_patient = c.post(
        "/api/v1/bookings",
        headers=t,
        json={"patient_id": p1, "station_id": st2, **SLOT, "parameters": PASSIVE},
    )
    assert same_patient.status_code == 409 and "patient" in same_patient.json()["detail"]["message"]
    # Back to back is not a clash; after cancelling, the slot is free.
    after = c.post(
        "/api/v1/bookings",
        headers=t,
        json={
            "patient_id": p2,
            "station_id": rig.station_id,
            "starts_at": SLOT["ends_at"],
            "ends_at": "2026-12-15T10:00:00+01:00",
            "parameters": PASSIVE,
        },
    )
    assert after.status_code == 201
    assert c.post(f"/api/v1/bookings/{first.json()['id']}/cancel", headers=t).status_code == 200
    again = c.post(
        "/api/v1/bookings",
        headers=t,
        json={"patient_id": p1, "station_id": st2, **SLOT, "parameters": PASSIVE},
    )
    assert again.status_code == 201
    # Rescheduling onto a taken slot is refused too.
    moved = c.patch(
        f"/api/v1/bookings/{after.json()['id']}",
        headers=t,
        json={"station_id": st2, "starts_at": "2026-12-15T09:10:00+01:00"},
    )
    assert moved.status_code == 409
    day = c.get("/api/v1/bookings", headers=t, params={"day": "2026-12-15"}).json()
    assert sorted(b["id"] for b in day) == sorted([after.json()["id"], again.json()["id"]])
    by_station = c.get("/api/v1/bookings", headers=t, params={"station_id": st2}).json()
    assert [b["id"] for b in by_station] == [again.json()["id"]]


def test_logins_are_throttled_and_passwords_need_twelve_characters(rig: ApiRig) -> None:
    rig.therapist("t.one")
    c = rig.client
    for _ in range(5):
        assert (
            c.post(
                "/api/v1/auth/token", json={"username": "t.one", "password": "wrong password!"}
            ).status_code
            == 401
        )
    locked = c.post(
        "/api/v1/auth/token", json={"username": "t.one", "password": "a long enough test password"}
    )
    assert locked.status_code == 429 and "Retry-After" in locked.headers
    short = c.post(
        "/api/v1/users",
        headers=rig.admin(),
        json={"username": "t.two", "full_name": "T", "role": "therapist", "password": "short"},
    )
    assert short.status_code == 422


def test_cookie_logins_need_the_csrf_header_to_change_anything(rig: ApiRig) -> None:
    rig.therapist("t.one")
    c = rig.client
    csrf = rig.login("t.one", "a long enough test password")
    body = {"code": "P-0009", "affected_side": "left", "finger_lengths_mm": [60] * 5}
    assert c.post("/api/v1/patients", json=body).status_code == 403
    assert c.post("/api/v1/patients", json=body, headers=csrf).status_code == 201
    assert c.get("/api/v1/patients").status_code == 200  # reads need no token
    r = c.get("/api/v1/health")
    assert r.headers["X-Content-Type-Options"] == "nosniff"
    assert "frame-ancestors 'self'" in r.headers["Content-Security-Policy"]
    assert r.headers["Cache-Control"] == "no-store"  # nothing of the API in a cache
    refused = c.get("/api/v1/patients/999999")  # errors carry the headers too
    assert refused.status_code == 404 and refused.headers["X-Frame-Options"] == "SAMEORIGIN"
    page = c.get("/")
    assert "Content-Security-Policy" in page.headers and "no-store" not in str(page.headers)
    assert c.post("/api/v1/auth/logout", headers=csrf).status_code == 204
    assert c.get("/api/v1/patients").status_code == 401


@pytest.mark.realtime
def test_an_idle_login_is_logged_off(database_url: str, tmp_path: Path) -> None:
    with api_rig(database_url, tmp_path, idle_timeout_s=1.0) as rig:
        _, t = rig.therapist("t.idle")
        assert rig.client.get("/api/v1/patients", headers=t).status_code == 200
        time.sleep(1.3)
        r = rig.client.get("/api/v1/patients", headers=t)
        assert r.status_code == 401 and "idle" in r.json()["detail"]


def test_a_therapy_plan_is_stored_with_its_parameters(rig: ApiRig) -> None:
    _, t = rig.therapist("t.plan")
    pid = rig.patient(t, "P-PLAN")
    body = {"title": "Passive, 4 weeks", "sessions_per_week": 5, "parameters": PASSIVE}
    r = rig.client.post(f"/api/v1/patients/{pid}/plans", headers=t, json=body)
    assert r.status_code == 201 and r.json()["mode"] == "passive"
    plans = rig.client.get(f"/api/v1/patients/{pid}/plans", headers=t).json()
    assert [p["parameters"]["repetitions"] for p in plans] == [3]
    bad = rig.client.post(
        f"/api/v1/patients/{pid}/plans", headers=t, json={**body, "sessions_per_week": 0}
    )
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"][-1] == "sessions_per_week"


@pytest.mark.realtime
def test_background_polling_does_not_keep_a_login_alive(database_url: str, tmp_path: Path) -> None:
    # Idle 3 s, a request every 0.9 s: a stall of up to 2 s between two requests (a busy
    # machine; at idle 1 s and 0.45 s the suite once saw a 401 there) does not log off.
    with api_rig(database_url, tmp_path, idle_timeout_s=3.0) as rig:
        _, t = rig.therapist("t.poll")
        _, other = rig.therapist("t.active")
        poll = {**t, "X-Pamdash-Background": "1"}
        for _ in range(4):  # 3.6 s: the active login is kept alive, the polling one is not
            time.sleep(0.9)
            assert rig.client.get("/api/v1/stations", headers=other).status_code == 200
        assert rig.client.get("/api/v1/stations", headers=poll).status_code == 401


def test_a_sessions_record_keeps_notes_and_pain_and_refuses_what_is_out_of_scale(
    rig: ApiRig,
) -> None:
    therapist_id, t = rig.therapist("t.record")
    pid = rig.patient(t, "P-REC")
    _, stranger = rig.therapist("t.stranger")
    engine = make_engine(rig.settings.resolved_database_url())
    try:
        run_id = start_run(
            engine,
            "passive",
            "rbfnno",
            patient_id=pid,
            station_id=rig.station_id,
            started_by_id=therapist_id,
        )
    finally:
        engine.dispose()
    url = f"/api/v1/sessions/{run_id}/record"
    empty = rig.client.get(url, headers=t).json()
    assert empty == {
        "run_id": run_id,
        "notes": "",
        "pain_before_nrs": None,
        "pain_after_nrs": None,
        "updated_at": None,
        "updated_by": None,
    }
    body = {"notes": "tolerated well; <b>not markup</b>", "pain_before_nrs": 3}
    stored = rig.client.put(url, headers=t, json=body)
    assert stored.status_code == 200, stored.text
    assert stored.json()["updated_by"] == "T.Record"
    after = {**body, "pain_after_nrs": 2}
    assert rig.client.put(url, headers=t, json=after).json()["pain_after_nrs"] == 2
    read = rig.client.get(url, headers=t).json()
    assert (read["notes"], read["pain_before_nrs"], read["pain_after_nrs"]) == (body["notes"], 3, 2)
    for bad, field in (
        ({"pain_after_nrs": 11}, "pain_after_nrs"),
        ({"pain_before_nrs": -1}, "pain_before_nrs"),
        ({"notes": "x" * 4001}, "notes"),
        ({"mood": "fine"}, "mood"),
    ):
        refused = rig.client.put(url, headers=t, json=bad)
        assert refused.status_code == 422, bad
        assert refused.json()["detail"][0]["loc"][-1] == field
    assert rig.client.get(url, headers=t).json()["pain_after_nrs"] == 2  # nothing half-written
    assert rig.client.get(url, headers=stranger).status_code in (403, 404)
    assert rig.client.put(url, headers=stranger, json=body).status_code in (403, 404)
    assert rig.client.get("/api/v1/sessions/999999/record", headers=t).status_code == 404


def test_a_range_of_motion_says_how_and_when_it_was_measured(rig: ApiRig) -> None:
    _, t = rig.therapist("t.rom")
    pid = rig.patient(t, "P-ROM")
    url = f"/api/v1/patients/{pid}/range-of-motion"
    rom = {"flexion_rad": [1.5, 1.6, 1.7, 1.6, 1.5], "extension_rad": [0.3] * 5}
    earlier = (datetime.now(UTC) - timedelta(days=3)).replace(microsecond=0)
    first = rig.client.post(
        url,
        headers=t,
        json={**rom, "source": "goniometer, passive", "measured_at": earlier.isoformat()},
    )
    assert first.status_code == 201, first.text
    assert first.json()["source"] == "goniometer, passive"
    assert datetime.fromisoformat(first.json()["measured_at"]) == earlier
    later = rig.client.post(url, headers=t, json={**rom, "source": "glove, active"})
    assert later.status_code == 201  # now, by default
    for bad, field in (
        ({"source": "guesswork"}, "source"),
        ({"measured_at": (datetime.now(UTC) + timedelta(days=1)).isoformat()}, "measured_at"),
        ({"measured_at": earlier.isoformat()}, "measured_at"),  # before the newest
        ({"measured_at": "2026-12-17T10:00:00"}, "measured_at"),  # no time zone
        ({"measured_at": "0001-01-01T00:00:00+14:00"}, "measured_at"),  # before year 1 in UTC
    ):
        refused = rig.client.post(url, headers=t, json={**rom, **bad})
        assert refused.status_code == 422, (bad, refused.text)
        assert refused.json()["detail"][0]["loc"][-1] == field, refused.json()
    stored = rig.client.get(url, headers=t).json()
    assert [r["source"] for r in stored] == ["goniometer, passive", "glove, active"]


def test_a_booking_beyond_the_patient_s_range_is_refused_when_made(rig: ApiRig) -> None:
    """The peak is checked against the newest range at booking time (and rescheduling),
    not only at start: 422 naming the finger, in radians and degrees, nothing stored."""
    _, t = rig.therapist("t.one")
    c = rig.client
    pid = rig.patient(t, "P-0001")
    rom = {"flexion_rad": [0.96, 1.6, 1.7, 1.6, 1.5], "extension_rad": [0.3] * 5}
    assert c.post(f"/api/v1/patients/{pid}/range-of-motion", headers=t, json=rom).status_code == 201
    booking = {"patient_id": pid, "station_id": rig.station_id, **SLOT}
    r = c.post(
        "/api/v1/bookings", headers=t, json={**booking, "parameters": {**PASSIVE, "peak_rad": 1.2}}
    )
    assert r.status_code == 422, r.text
    (error,) = r.json()["detail"]
    assert error["loc"] == ["body", "parameters", "peak_rad"]
    assert "thumb" in error["msg"] and "68.8°" in error["msg"] and "55.0°" in error["msg"]
    assert c.get("/api/v1/bookings", headers=t, params={"day": "2026-12-15"}).json() == []
    # Without the thumb the same peak is within range; raising it later is refused too.
    fingers = ["index", "middle", "ring", "little"]
    ok = c.post(
        "/api/v1/bookings",
        headers=t,
        json={**booking, "parameters": {**PASSIVE, "peak_rad": 1.2, "fingers": fingers}},
    )
    assert ok.status_code == 201, ok.text
    raised = c.patch(
        f"/api/v1/bookings/{ok.json()['id']}",
        headers=t,
        json={"parameters": {**PASSIVE, "peak_rad": 1.65, "fingers": fingers}},
    )
    assert raised.status_code == 422 and "middle" not in raised.json()["detail"][0]["msg"]
    assert "index" in raised.json()["detail"][0]["msg"]
    kept = c.get("/api/v1/bookings", headers=t, params={"day": "2026-12-15"}).json()
    assert [b["parameters"]["peak_rad"] for b in kept] == [1.2]

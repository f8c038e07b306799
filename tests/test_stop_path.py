"""The glove can always be stopped (issue 13, defect 1).

Nothing a live session depends on (its patient, station, booking, the user who started
it, the take it plays) can be deleted or disabled while it runs: 409 naming the session,
and the session still runs. Emergency stop, stop and pause work by station as well as
by run, from the server's memory: with the run's row gone from the database, and with
the database locked by another writer.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx2
import numpy as np
import pytest

from hardware.takes import Take, write_angle_csv
from tests.api_helpers import LONG_PASSIVE as PASSIVE
from tests.api_helpers import PASSWORD, ApiRig, api_rig

pytestmark = [pytest.mark.realtime, pytest.mark.slow]


@dataclass
class Live:
    rig: ApiRig
    db_path: Path
    auth: dict[str, str]
    therapist_id: int
    patient_id: int
    booking_id: int
    take_id: int
    run_id: int
    mirror_station_id: int
    mirror_run_id: int

    def status(self, run_id: int) -> str:
        r = self.rig.client.get(f"/api/v1/sessions/{run_id}", headers=self.auth)
        assert r.status_code == 200, r.text
        status: str = r.json()["status"]
        return status


def _take_csv() -> bytes:
    t = np.arange(3000) / 100.0  # 30 s: outlasts the module's tests
    angles = 0.5 * (1 - np.cos(t))[:, None] * np.ones(5)
    return write_angle_csv(Take(t, angles, 100.0, [], "glove")).encode()


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    """Two live sessions on SQLite: a booked passive one, and a mirror one playing a take."""
    d = tmp_path_factory.mktemp("stop")
    db_path = d / "pamdash.db"
    with api_rig(f"sqlite:///{db_path}", d, unattended_pause_s=600.0) as rig:
        c, admin = rig.client, rig.admin()
        therapist_id, auth = rig.therapist("t.stop")
        patient_id = rig.patient(auth, "P-STOP")
        start = datetime.now(UTC)
        r = c.post(
            "/api/v1/bookings",
            headers=auth,
            json={
                "patient_id": patient_id,
                "station_id": rig.station_id,
                "starts_at": start.isoformat(),
                "ends_at": (start + timedelta(hours=1)).isoformat(),
                "parameters": PASSIVE,
            },
        )
        assert r.status_code == 201, r.text
        booking_id = r.json()["id"]
        r = c.post("/api/v1/sessions", headers=auth, json={"booking_id": booking_id})
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]

        other = rig.patient(auth, "P-MIRROR")
        r = c.post(
            f"/api/v1/patients/{other}/takes",
            headers=auth,
            files={"file": ("take.csv", _take_csv(), "text/csv")},
            data={"format": "angle-csv"},
        )
        assert r.status_code == 201, r.text
        take_id = r.json()["id"]
        r = c.post("/api/v1/stations", headers=admin, json={"name": "Mirror bed"})
        assert r.status_code == 201, r.text
        mirror_station = r.json()["id"]
        mirror = {"mode": "mirror", "source": {"kind": "take", "take_id": take_id}}
        r = c.post(
            "/api/v1/sessions",
            headers=auth,
            json={"patient_id": other, "station_id": mirror_station, "parameters": mirror},
        )
        assert r.status_code == 201, r.text
        yield Live(
            rig,
            db_path,
            auth,
            therapist_id,
            patient_id,
            booking_id,
            take_id,
            run_id,
            mirror_station,
            r.json()["id"],
        )


def _refused(r: httpx2.Response, live: Live, run_id: int) -> None:
    assert r.status_code == 409, r.text
    detail = r.json()["detail"]
    assert detail["run_id"] == run_id
    assert f"live session {run_id}" in detail["message"]
    assert live.status(run_id) == "running"


def test_deleting_the_patient_of_a_live_session_is_409(live: Live) -> None:
    r = live.rig.client.delete(f"/api/v1/patients/{live.patient_id}", headers=live.rig.admin())
    _refused(r, live, live.run_id)


def test_deactivating_or_changing_the_station_of_a_live_session_is_409(live: Live) -> None:
    for change in ({"active": False}, {"driver": {"type": "simulated", "seed": 3}}):
        r = live.rig.client.patch(
            f"/api/v1/stations/{live.rig.station_id}", headers=live.rig.admin(), json=change
        )
        _refused(r, live, live.run_id)


def test_cancelling_or_moving_the_booking_of_a_live_session_is_409(live: Live) -> None:
    c = live.rig.client
    _refused(
        c.post(f"/api/v1/bookings/{live.booking_id}/cancel", headers=live.auth), live, live.run_id
    )
    later = (datetime.now(UTC) + timedelta(days=1)).isoformat()
    _refused(
        c.patch(
            f"/api/v1/bookings/{live.booking_id}", headers=live.auth, json={"starts_at": later}
        ),
        live,
        live.run_id,
    )


def test_deactivating_the_user_who_started_a_live_session_is_409(live: Live) -> None:
    r = live.rig.client.patch(
        f"/api/v1/users/{live.therapist_id}", headers=live.rig.admin(), json={"active": False}
    )
    _refused(r, live, live.run_id)
    assert live.rig.client.get("/api/v1/auth/me", headers=live.auth).status_code == 200


def test_deleting_the_take_a_live_session_plays_is_409(live: Live) -> None:
    r = live.rig.client.delete(f"/api/v1/takes/{live.take_id}", headers=live.auth)
    _refused(r, live, live.mirror_run_id)


def test_nothing_running_on_a_station_is_409_not_a_silent_success(live: Live) -> None:
    r = live.rig.client.post("/api/v1/stations/999/emergency-stop", headers=live.auth)
    assert r.status_code == 409 and "no session is running on station 999" in r.text


def test_anyone_logged_in_can_emergency_stop_a_station_even_with_the_database_locked(
    live: Live,
) -> None:
    """A therapist not assigned to the patient, beside the glove, presses the stop while
    another writer holds SQLite's write lock: vented at once, faulted, audited later."""
    c = live.rig.client
    c.post(
        "/api/v1/users",
        headers=live.rig.admin(),
        json={
            "username": "t.bystander",
            "full_name": "By Stander",
            "role": "therapist",
            "password": PASSWORD,
        },
    )
    bystander = live.rig.bearer("t.bystander")
    r = c.post(f"/api/v1/sessions/{live.mirror_run_id}/pause", headers=bystander)
    assert r.status_code == 403  # stop and pause stay the patient's therapists'
    r = c.post(f"/api/v1/stations/{live.mirror_station_id}/pause", headers=bystander)
    assert r.status_code == 403
    lock = sqlite3.connect(live.db_path, timeout=0.1)
    lock.execute("BEGIN IMMEDIATE")  # another writer holds the database
    try:
        t0 = time.monotonic()
        r = c.post(f"/api/v1/stations/{live.mirror_station_id}/emergency-stop", headers=bystander)
        took = time.monotonic() - t0
        assert r.status_code == 200, r.text
        assert r.json() == {
            "station_id": live.mirror_station_id,
            "run_id": live.mirror_run_id,
            "status": "faulted",
            "fault": r.json()["fault"],
        }
        assert "emergency stop from By Stander" in r.json()["fault"]
        assert took < 1.0, f"the stop waited {took:.2f} s for the database"
    finally:
        lock.rollback()
        lock.close()
    deadline = time.monotonic() + 5.0  # the session's pump writes what the lock held up
    stored: tuple[str, int] = ("", 0)
    while time.monotonic() < deadline and stored != ("faulted", 1):
        time.sleep(0.05)
        with sqlite3.connect(live.db_path) as db:
            (status,) = db.execute(
                "SELECT status FROM session_run WHERE id = ?", (live.mirror_run_id,)
            ).fetchone()
            (audited,) = db.execute(
                "SELECT count(*) FROM audit_log WHERE username = 't.bystander' AND detail LIKE ?",
                (f"session {live.mirror_run_id} on station%emergency-stop",),
            ).fetchone()
        stored = (status, audited)
    assert stored == ("faulted", 1)


def test_stop_and_pause_by_station_and_by_run_work_without_the_runs_row(live: Live) -> None:
    """The database says the run does not exist (its row deleted behind the server's
    back): pause, emergency stop and stop still reach the glove."""
    c, station = live.rig.client, live.rig.station_id
    with sqlite3.connect(live.db_path) as db:
        db.execute("PRAGMA foreign_keys=OFF")  # a row gone as if by hand, children kept
        db.execute("DELETE FROM session_run WHERE id = ?", (live.run_id,))
    assert c.get(f"/api/v1/sessions/{live.run_id}", headers=live.auth).status_code == 404
    r = c.post(f"/api/v1/stations/{station}/pause", headers=live.auth)
    assert r.status_code == 200 and r.json()["status"] == "paused", r.text
    r = c.post(f"/api/v1/sessions/{live.run_id}/emergency-stop", headers=live.auth)
    assert r.status_code == 404 and "was done on its glove" in r.text
    r = c.get(f"/api/v1/stations/{station}", headers=live.auth)
    assert r.json()["run_status"] == "faulted"
    r = c.post(f"/api/v1/stations/{station}/stop", headers=live.auth)
    assert r.status_code == 200 and r.json()["run_id"] == live.run_id, r.text
    r = c.get(f"/api/v1/stations/{station}", headers=live.auth)
    assert r.json()["run_id"] is None  # the station is free again

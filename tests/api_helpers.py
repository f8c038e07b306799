"""A pamdash server for tests: a migrated database, first-start accounts, a client.

``ApiRig.client`` is a Starlette ``TestClient`` over the real ASGI app with its
lifespan (real HTTP semantics, real database); the WebSocket and crash tests
use a real uvicorn instead (``tests/test_live.py``, ``tests/test_crash.py``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.app import create_app
from backend.bootstrap import first_start
from backend.settings import Settings
from backend.storage.database import make_engine
from backend.storage.models import Station
from tests.databases import create_pg, drop_pg, migrate, pg_template

PASSWORD = "a long enough test password"
LONG_PASSIVE = {"mode": "passive", "peak_rad": 0.8, "period_s": 4.0, "repetitions": 100}
"""A passive session that outlasts a module's tests (400 s): they stop it themselves."""


@dataclass
class ApiRig:
    client: TestClient
    settings: Settings
    admin_password: str
    station_id: int

    def login(self, username: str, password: str) -> dict[str, str]:
        """Log in by cookie; the headers a browser would then send (the CSRF token)."""
        r = self.client.post(
            "/api/v1/auth/login", json={"username": username, "password": password}
        )
        assert r.status_code == 200, r.text
        return {"X-CSRF-Token": r.json()["csrf_token"]}

    def bearer(self, username: str, password: str = PASSWORD) -> dict[str, str]:
        r = self.client.post(
            "/api/v1/auth/token", json={"username": username, "password": password}
        )
        assert r.status_code == 200, r.text
        return {"Authorization": f"Bearer {r.json()['access_token']}"}

    def admin(self) -> dict[str, str]:
        return self.bearer("admin", self.admin_password)

    def therapist(self, username: str) -> tuple[int, dict[str, str]]:
        """A new therapist account; its id and bearer headers."""
        r = self.client.post(
            "/api/v1/users",
            headers=self.admin(),
            json={
                "username": username,
                "full_name": username.title(),
                "role": "therapist",
                "password": PASSWORD,
            },
        )
        assert r.status_code == 201, r.text
        return r.json()["id"], self.bearer(username)

    def patient(self, headers: dict[str, str], code: str, **extra: Any) -> int:
        body = {
            "code": code,
            "affected_side": "right",
            "finger_lengths_mm": [60.0, 75.0, 80.0, 75.0, 60.0],
            **extra,
        }
        r = self.client.post("/api/v1/patients", headers=headers, json=body)
        assert r.status_code == 201, r.text
        patient_id: int = r.json()["id"]
        return patient_id


def prepare(database_url: str, data_dir: Path, **overrides: Any) -> tuple[Settings, str, int]:
    """Migrate, first start; the settings, the admin's password and the station's id."""
    migrate(database_url)
    overrides.setdefault("hand_view_port", 0)  # tests run side by side: system-chosen ports
    # A test client calls far faster than a person; tests/test_hardening.py tests the limit.
    overrides.setdefault("rate_limit_per_s", 0.0)
    # The start-up identification adds 13 s to each session; tests/test_hand_model_api.py
    # runs it (and a request's controller.hand_model still asks for it anywhere).
    overrides.setdefault("identify_hand", False)
    # The emergency stop's own process: tests/test_stop_line.py runs it on a real server.
    overrides.setdefault("stop_line", False)
    # A collection of the whole test process at each app's start: 0.2 s each, for nothing
    # a test of the API checks (the overload benchmark and the browser suite's server do).
    overrides.setdefault("settle_heap", False)
    settings = Settings(data_dir=data_dir, database_url=database_url, **overrides)
    engine = make_engine(database_url)
    made = first_start(engine)
    with Session(engine) as db:
        station_id = db.scalars(select(Station.id)).one()
    engine.dispose()
    return settings, made[0].password, station_id


@contextmanager
def api_rig(database_url: str, data_dir: Path, **overrides: Any) -> Iterator[ApiRig]:
    settings, password, station_id = prepare(database_url, data_dir, **overrides)
    with TestClient(create_app(settings)) as client:
        yield ApiRig(client, settings, password, station_id)


@contextmanager
def rig_on(database: str, data_dir: Path, name: str, **overrides: Any) -> Iterator[ApiRig]:
    """:func:`api_rig` on a new database: an SQLite file in ``data_dir``, or the PostgreSQL
    database ``name``, dropped afterwards."""
    sqlite = f"sqlite:///{data_dir / 'pamdash.db'}"
    url = sqlite if database == "sqlite" else create_pg(name, pg_template())
    try:
        with api_rig(url, data_dir, **overrides) as rig:
            yield rig
    finally:
        if database == "postgresql":
            drop_pg(name)

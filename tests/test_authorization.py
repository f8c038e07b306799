"""The authorisation matrix: every endpoint of the app, as each of four callers, gets the
status class it must; on SQLite and PostgreSQL.

The callers: ``anonymous`` (no login), ``admin``, ``own`` (the therapist the patient is
assigned to) and ``foreign`` (a therapist the patient is not assigned to). The patient
concerned is always the own therapist's. Allowed means 2xx, or a 409 where the state
makes it so (past authorisation); denied means 401 (nobody logged in) or 403.

Besides the status, each request is checked for what authorisation promises:

* a therapist's or an admin's successful access to patient data leaves an ``audit_log``
  row naming each patient whose data it read or wrote;
* a refused access to someone else's patient leaves a ``denied`` row naming the patient;
* a refused request changes nothing (the clinical tables and the live session's state
  are the same afterwards);
* lists show a therapist their own patients' records and nobody else's.

One rig per database: the matrix runs in order (a single live session serves the session
endpoints, which are exercised last: pause, resume, emergency stop, reset, stop), every
mismatch is collected, and the test fails once with all of them. Starting a session
starts a real control-loop process (seconds), so ``POST /sessions`` really starts one
session, by the own therapist; the matrix then checks that the denied callers are
refused before anything starts, and that allowed ones get past authorisation (the
station is busy: 409).

The WebSockets likewise, while the session runs: the live session's is accepted and then
closed (4401 nobody logged in, 4403 someone else's patient, audited as ``denied``);
the 3D hand's is refused at the handshake (401 nobody logged in, 403 someone else's
patient, audited as ``denied``; a viewer's WebSocket audited as ``read``).

The list of endpoints comes from the app's routes: an endpoint or WebSocket without an
entry here fails the test.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, Literal, cast

import httpx2
import pytest
from fastapi import FastAPI
from fastapi.routing import iter_route_contexts
from fastapi.testclient import TestClient
from sqlalchemy import Engine, func, select
from sqlalchemy.orm import Session
from starlette.routing import WebSocketRoute
from starlette.testclient import WebSocketDenialResponse
from starlette.websockets import WebSocketDisconnect
from viser import __version__ as viser_version

from backend.app import API_PREFIX, create_app
from backend.scales.definitions import FUGL_MEYER_HAND, FUGL_MEYER_WRIST
from backend.sessions.service import SessionRegistry
from backend.settings import Settings
from backend.storage.models import AuditEntry, Base, RangeOfMotionRecord
from tests.api_helpers import PASSWORD, prepare

Role = Literal["anonymous", "admin", "own", "foreign"]
ROLES: tuple[Role, ...] = ("anonymous", "foreign", "admin", "own")
"""The order each endpoint is called in: the denied callers first, while the state they
must not change is still there to change (the live session, before anyone stops it)."""

V = API_PREFIX
NOT_IN_MATRIX = {
    ("GET", f"{V}/openapi.json"),
    ("GET", f"{V}/health"),
    ("*", "/assets"),  # the built dashboard's scripts and styles (when it is built)
    ("GET", "/{name}"),  # its other static files
}
"""Public on purpose: the documentation, the liveness probe, the dashboard's files."""
LIVE_SOCKET = f"{V}/sessions/{{run_id}}/live"
HAND = f"{V}/stations/{{station_id}}/view/"
"""The station's 3D hand (viser's page and files, and its WebSocket, by the proxy)."""
HAND_SOCKET = HAND.rstrip("/")

PASSIVE_LONG = {"mode": "passive", "peak_rad": 1.0, "period_s": 8.0, "repetitions": 100}
"""The live session's: 800 s, so it does not end by itself during the test."""
PASSIVE = {"mode": "passive", "peak_rad": 1.0, "period_s": 8.0, "repetitions": 3}
ROM = {"flexion_rad": [1.5, 1.6, 1.7, 1.6, 1.5], "extension_rad": [0.3] * 5}
FUGL_MEYER = {
    "wrist": {i.key: 1 for i in FUGL_MEYER_WRIST},
    "hand": {i.key: 2 for i in FUGL_MEYER_HAND},
}
SCALES: dict[str, dict[str, Any]] = {
    "fugl-meyer": FUGL_MEYER,
    "arat": {"total": 30},
    "box-and-block": {"affected_blocks": 10, "unaffected_blocks": 60},
    "modified-ashworth": {
        "fingers": {f: "1" for f in ("thumb", "index", "middle", "ring", "little")}
    },
}
PLAN = {
    "title": "Passive, 4 weeks",
    "sessions_per_week": 5,
    "parameters": {"mode": "passive", "peak_rad": 1.0, "period_s": 8.0, "repetitions": 3},
}
CALIBRATION = {"fingers": [{"coefficients": [-1.0, 0.001], "raw_min": 0, "raw_max": 4000}] * 5}
STATE_TABLES = (
    "app_user",
    "patient_assignment",
    "patient",
    "range_of_motion",
    "clinical_scale",
    "calibration",
    "station",
    "therapy_plan",
    "booking",
    "session_run",
    "session_record",
    "take",
)
"""What a refused request must leave as it was (not the audit log, nor the logins)."""


# -- expectations --------------------------------------------------------------------------


@dataclass(frozen=True)
class Expect:
    allowed: bool
    statuses: frozenset[int] = frozenset()
    any_2xx: bool = False

    def accepts(self, status: int) -> bool:
        return (self.any_2xx and 200 <= status < 300) or status in self.statuses

    def __str__(self) -> str:
        return "/".join((["2xx"] if self.any_2xx else []) + [str(s) for s in sorted(self.statuses)])


OK = Expect(True, any_2xx=True)
STATEFUL = Expect(True, frozenset({409}), any_2xx=True)
"""A session's state change: 409 with the current status when the state does not allow it."""
BUSY = Expect(True, frozenset({409}))
"""Past authorisation, then refused: the station or the patient is in a session already."""
UNAUTHENTICATED = Expect(False, frozenset({401}))
FORBIDDEN = Expect(False, frozenset({403}))


def hand_view() -> dict[Role, Expect]:
    """The 3D hand of a station shows the patient on it: the rule of the patient's data."""
    return {"anonymous": UNAUTHENTICATED, "admin": OK, "own": OK, "foreign": FORBIDDEN}


def public() -> dict[Role, Expect]:
    return dict.fromkeys(ROLES, OK)


def logged_in() -> dict[Role, Expect]:
    return {"anonymous": UNAUTHENTICATED, "admin": OK, "own": OK, "foreign": OK}


def admin_only() -> dict[Role, Expect]:
    return {"anonymous": UNAUTHENTICATED, "admin": OK, "own": FORBIDDEN, "foreign": FORBIDDEN}


def assigned(ok: Expect = OK) -> dict[Role, Expect]:
    """The patient's data: an admin and the patient's own therapist."""
    return {"anonymous": UNAUTHENTICATED, "admin": ok, "own": ok, "foreign": FORBIDDEN}


# -- the rig ---------------------------------------------------------------------------------


@dataclass
class World:
    """The app, the four callers, and the records the matrix works on."""

    client: TestClient
    app: FastAPI
    credentials: dict[Role, dict[str, str]]
    headers: dict[Role, dict[str, str]]
    user_ids: dict[Role, int]
    patient: int
    """The own therapist's patient, the one every patient endpoint is called for."""
    foreign_patient: int
    """The foreign therapist's own patient."""
    booking: int
    station: int
    """Station 1: the live session runs on it."""
    spare_station: int
    spare_user: int
    run: int = 0
    counter: Iterator[int] = field(default_factory=itertools.count)

    @property
    def engine(self) -> Engine:
        return cast(Engine, self.app.state.engine)

    @property
    def registry(self) -> SessionRegistry:
        return cast(SessionRegistry, self.app.state.sessions)

    def fresh(self) -> int:
        return next(self.counter)

    def slot(self) -> dict[str, str]:
        """A half hour nothing else is booked in."""
        start = datetime(2027, 1, 4, 8, tzinfo=UTC) + timedelta(hours=self.fresh())
        return {
            "starts_at": start.isoformat(),
            "ends_at": (start + timedelta(minutes=30)).isoformat(),
        }

    def admin_post(self, path: str, body: dict[str, Any]) -> dict[str, Any]:
        r = self.client.post(path, headers=self.headers["admin"], json=body)
        assert r.status_code == 201, r.text
        out: dict[str, Any] = r.json()
        return out

    def new_patient(self) -> int:
        """Another of the own therapist's patients (for the calls that delete one)."""
        body = {
            "code": f"X-{self.fresh():04d}",
            "affected_side": "left",
            "finger_lengths_mm": [60.0] * 5,
            "therapist_ids": [self.user_ids["own"]],
        }
        return int(self.admin_post(f"{V}/patients", body)["id"])

    def new_booking(self) -> int:
        body = {
            "patient_id": self.patient,
            "station_id": self.spare_station,
            **self.slot(),
            "parameters": PASSIVE,
        }
        return int(self.admin_post(f"{V}/bookings", body)["id"])

    def token(self, role: Role) -> dict[str, str]:
        r = self.client.post(f"{V}/auth/token", json=self.credentials[role])
        assert r.status_code == 200, r.text
        return {"Authorization": f"Bearer {r.json()['access_token']}"}


@pytest.fixture
def world(database_url: str, tmp_path: Path) -> Iterator[World]:
    # No unattended pause: the live session changes state only when the matrix asks.
    settings, admin_password, station = prepare(database_url, tmp_path, unattended_pause_s=3600.0)
    app = create_app(settings)
    with TestClient(app) as client:

        def login(credentials: dict[str, str]) -> dict[str, str]:
            r = client.post(f"{V}/auth/token", json=credentials)
            assert r.status_code == 200, r.text
            return {"Authorization": f"Bearer {r.json()['access_token']}"}

        admin = {"username": "admin", "password": admin_password}
        own = {"username": "t.own", "password": PASSWORD}
        foreign = {"username": "t.foreign", "password": PASSWORD}
        headers: dict[Role, dict[str, str]] = {"anonymous": {}, "admin": login(admin)}

        def post(role: Role, path: str, body: dict[str, Any]) -> int:
            r = client.post(f"{V}{path}", headers=headers[role], json=body)
            assert r.status_code == 201, r.text
            return int(r.json()["id"])

        def therapist(username: str) -> int:
            body = {"username": username, "full_name": username.title(), "role": "therapist"}
            return post("admin", "/users", {**body, "password": PASSWORD})

        def patient(role: Role, code: str) -> int:
            body = {"code": code, "affected_side": "right", "finger_lengths_mm": [60.0] * 5}
            return post(role, "/patients", body)

        user_ids: dict[Role, int] = {
            "admin": int(client.get(f"{V}/auth/me", headers=headers["admin"]).json()["user"]["id"]),
            "own": therapist("t.own"),
            "foreign": therapist("t.foreign"),
        }
        headers |= {"own": login(own), "foreign": login(foreign)}
        spare_station = post("admin", "/stations", {"name": "Station 2"})
        w = World(
            client=client,
            app=app,
            # Logging in is for everybody: "anonymous" logs in as the own therapist.
            credentials={"anonymous": own, "admin": admin, "own": own, "foreign": foreign},
            headers=headers,
            user_ids=user_ids,
            patient=patient("own", "P-OWN"),
            foreign_patient=patient("foreign", "P-FOREIGN"),
            booking=0,
            station=station,
            spare_station=spare_station,
            spare_user=therapist("t.spare"),
        )
        w.booking = w.new_booking()
        theirs = {"patient_id": w.foreign_patient, "station_id": spare_station, **w.slot()}
        post("foreign", "/bookings", {**theirs, "parameters": PASSIVE})
        try:
            yield w
        finally:
            client.cookies.clear()
            if w.run and w.registry.runner(w.run) is not None:
                client.post(f"{V}/sessions/{w.run}/stop", headers=headers["admin"])


# -- the matrix ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Call:
    """One concrete request: the address, body, query, and whose data it concerns."""

    url: str | None = None
    """``None``: the case's route with the usual ids."""
    json: Any = None
    params: dict[str, Any] | None = None
    headers: dict[str, str] | None = None
    """Instead of the caller's own (a fresh login, for logging out)."""
    patient: int | None = None
    """The patient whose data it reads or writes, if not the usual one."""
    files: dict[str, tuple[str, bytes, str]] | None = None
    """A multipart upload."""
    data: dict[str, str] | None = None
    """The form fields of a multipart upload."""


Build = Callable[[World, Role], Call]
Audited = Callable[[World, Call, httpx2.Response], set[int]]
Check = Callable[[World, Role, httpx2.Response], str | None]


def usual_ids(w: World, route: str) -> str:
    return route.format(
        patient_id=w.patient,
        booking_id=w.booking,
        run_id=w.run,
        station_id=w.station,
        user_id=w.spare_user,
    )


def body(json: Any = None, **params: Any) -> Build:
    """The route with the usual ids, this body and this query."""
    return lambda w, role: Call(json=json, params=params or None)


def concerned(w: World, call: Call, _: httpx2.Response) -> set[int]:
    return {w.patient if call.patient is None else call.patient}


def listed(key: str) -> Audited:
    """Every patient a list shows."""
    return lambda w, call, r: {int(item[key]) for item in r.json()}


def created(w: World, call: Call, r: httpx2.Response) -> set[int]:
    return {int(r.json()["id"])}


def shows_own_only(key: str) -> Check:
    """A list shows the patient to an admin and the own therapist, never to another one;
    and the own therapist not the other therapist's patient."""

    def check(w: World, role: Role, r: httpx2.Response) -> str | None:
        shown = {item[key] for item in r.json()}
        if role in ("admin", "own") and w.patient not in shown:
            return f"the own patient {w.patient} is missing from the list ({sorted(shown)})"
        if role == "foreign" and w.patient in shown:
            return f"the list shows patient {w.patient}, who is not assigned to this therapist"
        if role == "own" and w.foreign_patient in shown:
            return f"the list shows the other therapist's patient {w.foreign_patient}"
        return None

    return check


def is_me(w: World, role: Role, r: httpx2.Response) -> str | None:
    me = r.json()["user"]["username"]
    return None if me == w.credentials[role]["username"] else f"logged in as {me}"


def logged_out(w: World, role: Role, r: httpx2.Response) -> str | None:
    """The token logged out no longer works."""
    token = {"Authorization": r.request.headers["authorization"]}
    after = w.client.get(f"{V}/auth/me", headers=token).status_code
    return None if after == 401 else f"the token still works after logging out ({after})"


def assigned_to_creator(w: World, role: Role, r: httpx2.Response) -> str | None:
    """A therapist's new patient is theirs; an admin's is nobody's until assigned."""
    expected = [] if role == "admin" else [w.user_ids[role]]
    got = r.json()["therapist_ids"]
    return None if got == expected else f"assigned to {got}, expected {expected}"


@dataclass(frozen=True)
class Case:
    method: str
    route: str
    expect: Mapping[Role, Expect]
    build: Build = field(default=lambda w, role: Call())
    """The request per caller; by default the route with the usual ids and no body."""
    variant: str = ""
    audited: Audited | None = None
    """The patients an allowed call must leave an audit row for; ``None``: not patient data."""
    denial_audited: bool = False
    """A refused foreign therapist leaves a ``denied`` row (refused by assignment, not role)."""
    check: Check | None = None

    @property
    def name(self) -> str:
        return f"{self.method} {self.route}" + (f" [{self.variant}]" if self.variant else "")


def patient_case(
    method: str, route: str, build: Build | None = None, ok: Expect = OK, variant: str = ""
) -> Case:
    """An endpoint on the own therapist's patient's data."""
    return Case(method, route, assigned(ok), build or body(), variant, concerned, True)


def start_body(w: World) -> dict[str, Any]:
    return {"patient_id": w.patient, "station_id": w.station, "parameters": PASSIVE_LONG}


def retract(kind: str, record: dict[str, Any]) -> Build:
    """Retract a record of the patient's made for this call."""

    def build(w: World, role: Role) -> Call:
        made = w.admin_post(f"{V}/patients/{w.patient}/{kind}", record)["id"]
        return Call(f"{V}/patients/{w.patient}/{kind}/{made}")

    return build


def confirm_range(w: World, role: Role) -> Call:
    """Confirm a range of motion of the patient's that waits for it (as a glove assessment
    leaves one: entered here by the admin, its confirmation then taken back)."""
    made = w.admin_post(f"{V}/patients/{w.patient}/range-of-motion", ROM)["id"]
    with Session(w.engine) as db, db.begin():
        record = db.get_one(RangeOfMotionRecord, made)
        record.confirmed_at = None
        record.confirmed_by_id = None
    return Call(f"{V}/patients/{w.patient}/range-of-motion/{made}/confirm")


def retract_scale(w: World, role: Role) -> Call:
    """Retract an ARAT of the patient's, entered by the admin for this call, with a reason."""
    made = w.admin_post(f"{V}/patients/{w.patient}/scales/arat", SCALES["arat"])["id"]
    return Call(f"{V}/patients/{w.patient}/scales/{made}", params={"reason": "entered in error"})


def edit_plan(w: World, role: Role) -> Call:
    """Rename a plan of the own patient's, made by the admin for this call."""
    made = w.admin_post(f"{V}/patients/{w.patient}/plans", PLAN)["id"]
    return Call(f"{V}/patients/{w.patient}/plans/{made}", {"title": f"Plan {w.fresh()}"})


def delete_fresh(w: World, role: Role) -> Call:
    patient = w.new_patient()
    return Call(f"{V}/patients/{patient}", patient=patient)


TAKE_CSV = (
    "time_s,thumb_rad,index_rad,middle_rad,ring_rad,little_rad\n"
    + "".join(f"{k / 100:.2f},0.1,0.2,0.3,0.2,0.1\n" for k in range(50))
).encode()
REFUSED_SOURCE = Expect(True, frozenset({400}))
"""Past authorisation, then refused: no LSL stream of that name exists."""


MARKER_SET_TOML = (
    'wrist = "W"\n[fingers]\n'
    + "".join(
        f'{f} = ["{f}1", "{f}2", "{f}3"]\n' for f in ("thumb", "index", "middle", "ring", "little")
    )
).encode()


def new_marker_set(w: World, role: Role) -> Call:
    return Call(
        data={"name": f"lab-{w.fresh()}"},
        files={"file": ("lab.toml", MARKER_SET_TOML, "application/toml")},
    )


def upload(w: World, role: Role) -> Call:
    return Call(files={"file": ("take.csv", TAKE_CSV, "text/csv")})


def fresh_take(w: World, role: Role, suffix: str = "") -> Call:
    """A take of the own patient, made by the admin, for this call."""
    r = w.client.post(
        f"{V}/patients/{w.patient}/takes",
        headers=w.headers["admin"],
        files={"file": ("take.csv", TAKE_CSV, "text/csv")},
    )
    assert r.status_code == 201, r.text
    return Call(url=f"{V}/takes/{r.json()['id']}{suffix}")


def matrix() -> list[Case]:
    """Every endpoint, in the order the matrix runs them."""
    p = f"{V}/patients/{{patient_id}}"
    b = f"{V}/bookings/{{booking_id}}"
    s = f"{V}/sessions/{{run_id}}"
    st = f"{V}/stations/{{station_id}}"
    new_user = {"full_name": "New", "role": "therapist", "password": PASSWORD}
    return [
        Case("GET", "/", public()),  # the landing page: says where the API is, nothing more
        # -- logging in and out
        Case(
            "POST",
            f"{V}/auth/login",
            public(),
            lambda w, role: Call(json=w.credentials[role]),
            check=is_me,
        ),
        Case("POST", f"{V}/auth/token", public(), lambda w, role: Call(json=w.credentials[role])),
        Case("GET", f"{V}/auth/me", logged_in(), check=is_me),
        Case(
            "POST",
            f"{V}/auth/logout",
            logged_in(),
            lambda w, role: Call(headers={} if role == "anonymous" else w.token(role)),
            check=logged_out,
        ),
        # -- accounts
        Case("GET", f"{V}/users", admin_only()),
        Case("GET", f"{V}/audit", admin_only()),
        Case("GET", f"{V}/audit", admin_only(), body(format="csv"), variant="csv"),
        Case(
            "POST",
            f"{V}/users",
            admin_only(),
            lambda w, role: Call(json={"username": f"u.{w.fresh()}", **new_user}),
        ),
        Case(
            "PATCH",
            f"{V}/users/{{user_id}}",
            admin_only(),
            lambda w, role: Call(json={"full_name": f"Spare {w.fresh()}"}),
        ),
        # -- patients
        Case("GET", f"{V}/patients", logged_in(), audited=listed("id"), check=shows_own_only("id")),
        Case(
            "POST",
            f"{V}/patients",
            logged_in(),
            lambda w, role: Call(
                json={
                    "code": f"N-{w.fresh():04d}",
                    "affected_side": "left",
                    "finger_lengths_mm": [60.0] * 5,
                }
            ),
            audited=created,
            check=assigned_to_creator,
        ),
        patient_case("GET", p),
        patient_case("PATCH", p, lambda w, role: Call(json={"notes": f"seen {w.fresh()}"})),
        Case("DELETE", p, admin_only(), delete_fresh, audited=concerned),
        Case(
            "PUT",
            f"{p}/therapists",
            admin_only(),
            lambda w, role: Call(json={"therapist_ids": [w.user_ids["own"]]}),
            audited=concerned,
        ),
        patient_case("GET", f"{p}/range-of-motion"),
        patient_case("POST", f"{p}/range-of-motion", body(ROM)),
        patient_case(
            "DELETE", f"{p}/range-of-motion/{{record_id}}", retract("range-of-motion", ROM)
        ),
        patient_case("POST", f"{p}/range-of-motion/{{record_id}}/confirm", confirm_range),
        patient_case("GET", f"{p}/resistance"),
        patient_case("GET", f"{p}/scales"),
        *(patient_case("POST", f"{p}/scales/{name}", body(b)) for name, b in SCALES.items()),
        patient_case("DELETE", f"{p}/scales/{{record_id:int}}", retract_scale),
        patient_case("GET", f"{p}/plans"),
        patient_case("POST", f"{p}/plans", body(PLAN)),
        patient_case("PATCH", f"{p}/plans/{{plan_id}}", edit_plan),
        patient_case("GET", f"{p}/calibrations"),
        # -- mirror mode: takes and sources
        patient_case("POST", f"{p}/takes", upload),
        patient_case("GET", f"{p}/takes"),
        patient_case(
            "POST",
            f"{p}/takes/record",
            body({"name": "live", "lsl_name": "absent", "duration_s": 1.0}),
            REFUSED_SOURCE,
        ),
        patient_case("GET", f"{V}/takes/{{take_id}}", fresh_take),
        patient_case("DELETE", f"{V}/takes/{{take_id}}", fresh_take),
        Case("GET", f"{V}/mirror/sources", logged_in()),
        Case("GET", f"{V}/marker-sets", logged_in()),
        Case("POST", f"{V}/marker-sets", admin_only(), new_marker_set),
        patient_case("POST", f"{p}/calibrations", body(CALIBRATION)),
        patient_case(
            "DELETE", f"{p}/calibrations/{{record_id}}", retract("calibrations", CALIBRATION)
        ),
        # -- reports and exports of the patient (the live session is in them, in progress)
        patient_case("GET", f"{p}/report.pdf"),
        patient_case("GET", f"{p}/statistics"),
        patient_case("GET", f"{p}/statistics", body(format="csv"), variant="csv"),
        patient_case("GET", f"{p}/fhir"),
        # -- stations
        Case("GET", f"{V}/stations", logged_in()),
        Case("GET", f"{V}/stations/{{station_id}}", logged_in()),
        Case(
            "POST",
            f"{V}/stations",
            admin_only(),
            lambda w, role: Call(json={"name": f"Station {w.fresh() + 10}"}),
        ),
        Case(
            "PATCH",
            f"{V}/stations/{{station_id}}",
            admin_only(),
            lambda w, role: Call(
                f"{V}/stations/{w.spare_station}", {"location": f"room {w.fresh()}"}
            ),
        ),
        # -- the live session's station's 3D hand: its patient's
        Case(
            "GET",
            HAND,
            hand_view(),
            lambda w, role: Call(f"{V}/stations/{w.station}/view/"),
            denial_audited=True,
        ),
        Case(
            "GET",
            f"{HAND}{{path:path}}",
            hand_view(),
            lambda w, role: Call(f"{V}/stations/{w.station}/view/index.html"),
            denial_audited=True,
        ),
        # -- bookings
        Case(
            "GET",
            f"{V}/bookings",
            logged_in(),
            audited=listed("patient_id"),
            check=shows_own_only("patient_id"),
        ),
        patient_case(
            "GET",
            f"{V}/bookings",
            lambda w, role: Call(params={"patient_id": w.patient}),
            variant="?patient_id",
        ),
        patient_case(
            "POST",
            f"{V}/bookings",
            lambda w, role: Call(
                json={
                    "patient_id": w.patient,
                    "station_id": w.spare_station,
                    **w.slot(),
                    "parameters": PASSIVE,
                }
            ),
        ),
        patient_case("GET", b),
        patient_case("PATCH", b, lambda w, role: Call(json=w.slot())),
        patient_case(
            "POST", f"{b}/cancel", lambda w, role: Call(f"{V}/bookings/{w.new_booking()}/cancel")
        ),
        # -- sessions: the own therapist's live one, started before the matrix runs
        patient_case(
            "POST",
            f"{V}/sessions",
            lambda w, role: Call(json=start_body(w)),
            ok=BUSY,
            variant="ad hoc",
        ),
        patient_case(
            "POST",
            f"{V}/sessions",
            lambda w, role: Call(json={"booking_id": w.booking}),
            ok=BUSY,
            variant="booked",
        ),
        Case(
            "GET",
            f"{V}/sessions",
            logged_in(),
            audited=listed("patient_id"),
            check=shows_own_only("patient_id"),
        ),
        patient_case(
            "GET",
            f"{V}/sessions",
            lambda w, role: Call(params={"patient_id": w.patient}),
            variant="?patient_id",
        ),
        patient_case("GET", s),
        patient_case("GET", f"{s}/statistics"),
        patient_case("GET", f"{s}/events"),
        patient_case("GET", f"{s}/repetitions"),
        patient_case("GET", f"{s}/record"),
        patient_case("PUT", f"{s}/record", body({"notes": "matrix", "pain_before_nrs": 2})),
        patient_case("GET", f"{s}/samples"),
        patient_case("GET", f"{s}/samples", body(format="csv"), variant="csv"),
        patient_case("GET", f"{s}/report.pdf"),
        patient_case("POST", f"{s}/pause", body({"reason": "matrix"}), ok=STATEFUL),
        patient_case("POST", f"{s}/resume", ok=STATEFUL),
        # the stop path by station: the glove's station is what a person beside it knows
        patient_case("POST", f"{st}/pause", body({"reason": "matrix"}), ok=STATEFUL),
        patient_case("POST", f"{s}/emergency-stop", ok=STATEFUL),
        Case(
            "POST",
            f"{st}/emergency-stop",
            {"anonymous": UNAUTHENTICATED, "admin": STATEFUL, "own": STATEFUL, "foreign": STATEFUL},
            audited=concerned,  # anyone beside a glove may vent it, and is named for it
        ),
        patient_case("POST", f"{s}/reset", ok=STATEFUL),
        patient_case("POST", f"{st}/stop", body({"reason": "matrix"}), ok=STATEFUL),
        patient_case("POST", f"{s}/stop", body({"reason": "matrix"}), ok=STATEFUL),
    ]


# -- running it ------------------------------------------------------------------------------


def app_endpoints(app: FastAPI) -> tuple[set[tuple[str, str]], set[str]]:
    """The app's HTTP endpoints as (method, path), less the documentation's; its WebSockets."""
    http: set[tuple[str, str]] = set()
    sockets: set[str] = set()
    for route in iter_route_contexts(app.routes):
        path = str(route.path)
        if isinstance(route.original_route, WebSocketRoute):
            sockets.add(path)
            continue
        methods = route.methods or {"*"}  # a mount: no method of its own
        http |= {(method, path) for method in methods - {"HEAD"}}
    return http - NOT_IN_MATRIX, sockets


def fingerprint(w: World) -> object:
    """The clinical tables and the live session's state."""
    with w.engine.connect() as conn:
        tables = [
            [tuple(row) for row in conn.execute(select(t).order_by(*t.primary_key.columns))]
            for t in (Base.metadata.tables[name] for name in STATE_TABLES)
        ]
    runner = w.registry.runner(w.run) if w.run else None
    return tables, None if runner is None else runner.status


def last_audit_id(w: World) -> int:
    with w.engine.connect() as conn:
        return int(conn.scalar(select(func.max(AuditEntry.id))) or 0)


def audit_since(w: World, mark: int) -> list[tuple[str, str, int | None]]:
    """(username, action, patient_id) of the audit rows after ``mark``."""
    with w.engine.connect() as conn:
        rows = conn.execute(
            select(AuditEntry.username, AuditEntry.action, AuditEntry.patient_id).where(
                AuditEntry.id > mark
            )
        )
        return [(u, a, p) for u, a, p in rows]


def exercise(w: World, case: Case, role: Role) -> tuple[list[str], httpx2.Response]:
    """Call ``case`` as ``role``; what is wrong with the outcome, and the response."""
    expect = case.expect[role]
    call = case.build(w, role)
    url = call.url or usual_ids(w, case.route)
    headers = w.headers[role] if call.headers is None else call.headers
    may_refuse = not expect.allowed or bool(expect.statuses)
    before = fingerprint(w) if may_refuse else None
    mark = last_audit_id(w)
    w.client.cookies.clear()  # a login's cookie must not authenticate the next caller
    r = w.client.request(
        case.method,
        url,
        headers=headers,
        json=call.json,
        params=call.params,
        files=call.files,
        data=call.data,
    )
    w.client.cookies.clear()
    who = f"{case.name} as {role}"
    if not expect.accepts(r.status_code):
        return [f"{who}: got {r.status_code}, expected {expect}: {r.text[:300]}"], r
    problems = []
    rows = audit_since(w, mark)
    username = w.credentials[role]["username"]
    if r.is_success:
        if case.audited is not None and role != "anonymous":
            missing = case.audited(w, call, r)
            for _ in range(20):  # a live session's commands are audited by its pump, soon after
                rows = audit_since(w, mark)
                missing -= {p for u, a, p in rows if u == username and a != "denied"}
                if not missing:
                    break
                time.sleep(0.05)
            if missing:
                problems.append(f"{who}: no audit row names patient(s) {sorted(missing)}")
        if case.check is not None and (msg := case.check(w, role, r)) is not None:
            problems.append(f"{who}: {msg}")
    elif fingerprint(w) != before:
        problems.append(f"{who}: refused ({r.status_code}) but the database or session changed")
    if r.status_code == 403 and case.denial_audited:
        (patient,) = concerned(w, call, r)
        if (username, "denied", patient) not in rows:
            problems.append(f"{who}: refused, but no 'denied' audit row names patient {patient}")
    return problems, r


def connect(w: World, url: str, role: Role, subprotocols: list[str] | None) -> str:
    """Open a WebSocket as ``role``: ``accepted`` (and a first message came), ``refused
    <status>`` (the handshake denied) or ``closed <code>`` (closed with that code)."""
    try:
        # A copy: the test client adds the subprotocols header to the dict it is given.
        headers = dict(w.headers[role])
        with w.client.websocket_connect(url, headers=headers, subprotocols=subprotocols) as ws:
            first = ws.receive()
        if first["type"] == "websocket.close":
            return f"closed {first['code']}"
        return "accepted" if first["type"] == "websocket.send" else f"sent {first}"
    except WebSocketDenialResponse as refused:
        return f"refused {refused.status_code}"
    except WebSocketDisconnect as closed:
        return f"closed {closed.code}"


@dataclass(frozen=True)
class Socket:
    route: str
    url: Callable[[World], str]
    expect: Mapping[Role, str]
    subprotocols: list[str] | None = None
    audited: bool = False
    """An accepted caller leaves a ``read`` row naming the patient, a refused foreign
    therapist a ``denied`` one."""


def sockets() -> list[Socket]:
    live: dict[Role, str] = {"anonymous": "closed 4401", "foreign": "closed 4403"}
    hand: dict[Role, str] = {"anonymous": "refused 401", "foreign": "refused 403"}
    for allowed in (live, hand):
        allowed |= {"admin": "accepted", "own": "accepted"}
    viser = [f"viser-v{viser_version}"]  # the subprotocol viser's client offers
    return [
        Socket(LIVE_SOCKET, lambda w: f"{V}/sessions/{w.run}/live", live, audited=True),
        Socket(HAND_SOCKET, lambda w: f"{V}/stations/{w.station}/view", hand, viser, audited=True),
        Socket(
            f"{HAND}{{path:path}}",
            lambda w: f"{V}/stations/{w.station}/view/ws",
            hand,
            viser,
            audited=True,
        ),
    ]


def check_sockets(w: World) -> list[str]:
    """Every WebSocket, as every caller, while the live session runs."""
    problems = []
    for socket in sockets():
        for role in ROLES:
            mark = last_audit_id(w)
            got = connect(w, socket.url(w), role, socket.subprotocols)
            who = f"WS {socket.route} as {role}"
            if got != socket.expect[role]:
                problems.append(f"{who}: {got}, expected {socket.expect[role]}")
                continue
            action = {"anonymous": None, "foreign": "denied"}.get(role, "read")
            row = (w.credentials[role]["username"], action, w.patient)
            if socket.audited and action is not None and row not in audit_since(w, mark):
                problems.append(f"{who}: no {action!r} audit row names patient {w.patient}")
    return problems


def test_the_matrix_has_every_endpoint_and_every_caller() -> None:
    app_http, app_sockets = app_endpoints(create_app(Settings(database_url="sqlite://")))
    cases = matrix()
    in_matrix = {(c.method, c.route) for c in cases}
    assert in_matrix - app_http == set(), "matrix entries for endpoints the app does not have"
    assert app_http - in_matrix == set(), "endpoints without an entry in the matrix"
    assert app_sockets == {s.route for s in sockets()}, "a WebSocket without a test"
    assert [c.name for c in cases if set(c.expect) != set(ROLES)] == []


@pytest.mark.slow
def test_the_authorisation_matrix(world: World) -> None:
    # The one real start: the own therapist's session, which the matrix later stops.
    start = Case(
        "POST",
        f"{V}/sessions",
        {"own": Expect(True, frozenset({201}))},
        lambda w, role: Call(json=start_body(w)),
        "the live session",
        concerned,
    )
    problems, r = exercise(world, start, "own")
    assert not problems, problems
    world.run = int(r.json()["id"])
    problems += check_sockets(world)
    for case in matrix():
        for role in ROLES:
            problems += exercise(world, case, role)[0]
    assert world.registry.runner(world.run) is None, "the matrix should have stopped the session"
    assert not problems, f"{len(problems)} authorisation problems:\n" + "\n".join(problems)

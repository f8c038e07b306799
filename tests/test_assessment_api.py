"""Assessment sessions through the API, on the simulated glove with a simulated patient: a
finger without a confirmed range is a 422 naming it, with nothing stored; what a completed
assessment measured waits unconfirmed until a therapist confirms it, and only then limits
the patient's sessions; the resistance index is stored per finger; the live telemetry
carries the running test's instruction to the patient."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.storage.database import make_engine
from backend.storage.models import RangeOfMotionRecord, ResistanceRecord, SessionRun
from tests.api_helpers import ApiRig, api_rig

V = "/api/v1"
PATIENT = {"flexion_capacity_n_m": [0.02, 0.05, 0.04, 0.05, 0.02], "extension_capacity_n_m": 0.01}


@contextmanager
def _assessment_rig(
    tmp_path: Path, seed: int, therapist: str, code: str, speed: float = 1.0
) -> Iterator[tuple[ApiRig, dict[str, str], int]]:
    """A server whose station's simulated glove has :data:`PATIENT` in it (its time
    ``speed`` times the wall clock's); a therapist's headers and a patient of theirs."""
    with api_rig(f"sqlite:///{tmp_path / 'db.sqlite'}", tmp_path, unattended_pause_s=600.0) as rig:
        driver = {"type": "simulated", "seed": seed, "patient": PATIENT, "speed": speed}
        r = rig.client.patch(
            f"{V}/stations/{rig.station_id}", headers=rig.admin(), json={"driver": driver}
        )
        assert r.status_code == 200, r.text
        _, headers = rig.therapist(therapist)
        yield rig, headers, rig.patient(headers, code)


def _start(rig: ApiRig, headers: dict[str, str], patient_id: int, **params: Any) -> Any:
    return rig.client.post(
        f"{V}/sessions",
        headers=headers,
        json={
            "patient_id": patient_id,
            "station_id": rig.station_id,
            "parameters": {"mode": "assessment", **params},
        },
    )


def _wait_completed(rig: ApiRig, headers: dict[str, str], run_id: int, timeout_s: float) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        run = rig.client.get(f"{V}/sessions/{run_id}", headers=headers).json()
        if run["status"] not in ("running",):
            return run
        time.sleep(0.5)
    raise AssertionError(f"session {run_id} still running")


def _glove_seconds(rig: ApiRig, headers: dict[str, str], run_id: int) -> float:
    """How long a run lasted on its glove's clock: its samples' last time."""
    r = rig.client.get(f"{V}/sessions/{run_id}/samples", headers=headers, params={"format": "csv"})
    assert r.status_code == 200, r.text
    last = r.text.strip().splitlines()[-1]
    return float(last.split(",")[0])


def _count(
    rig: ApiRig, model: type[SessionRun | RangeOfMotionRecord | ResistanceRecord], patient_id: int
) -> int:
    engine = make_engine(rig.settings.resolved_database_url())
    with Session(engine) as db:
        n = db.scalar(select(func.count()).select_from(model).where(model.patient_id == patient_id))
    engine.dispose()
    return int(n or 0)


def test_assessments_store_unconfirmed_results_that_limit_sessions_once_confirmed(
    tmp_path: Path,
) -> None:
    # The glove's time 10 times the wall clock's (``speed``): what the patient lives through
    # is the glove's time, checked below; the telemetry's test below runs in real time.
    with _assessment_rig(tmp_path, 3, "t.assess", "P-ASSESS", speed=10.0) as (rig, headers, pid):
        # No confirmed range: the passive test and the resistance index are refused, naming
        # the finger, and nothing is stored (not even a run).
        r = _start(rig, headers, pid, tests=["passive_range"])
        assert r.status_code == 422, r.text
        assert r.json()["detail"][0]["loc"] == ["body", "parameters", "fingers"]
        assert "the thumb has no confirmed range of motion" in r.json()["detail"][0]["msg"]
        r = _start(rig, headers, pid, tests=["resistance"], fingers=["ring", "little"])
        assert r.status_code == 422 and "the ring has no confirmed" in r.text
        assert _count(rig, SessionRun, pid) == 0 and _count(rig, RangeOfMotionRecord, pid) == 0

        # The active test needs no range; its result waits for a therapist.
        r = _start(rig, headers, pid, tests=["active_range"])
        assert r.status_code == 201, r.text
        run = _wait_completed(rig, headers, r.json()["id"], 60.0)
        assert run["status"] == "completed", run
        assert run["end_reason"] == "the assessment ran to its end"
        ranges = rig.client.get(f"{V}/patients/{pid}/range-of-motion", headers=headers).json()
        assert len(ranges) == 1
        active = ranges[0]
        assert active["source"] == "glove, active" and active["run_id"] == run["id"]
        assert active["confirmed_at"] is None and active["confirmed_by"] is None
        assert 0.3 < active["flexion_rad"][1] < 0.8  # the index, by the patient's own torque
        assert active["flexion_rad"][0] < active["flexion_rad"][1]  # a weaker thumb
        patient = rig.client.get(f"{V}/patients/{pid}", headers=headers).json()
        assert patient["range_of_motion"] is None  # unconfirmed: sessions still use Table 2
        passive = {"mode": "passive", "peak_rad": 1.0, "period_s": 8.0, "repetitions": 1}
        passive_start = {"patient_id": pid, "station_id": rig.station_id, "parameters": passive}

        url = f"{V}/patients/{pid}/range-of-motion/{active['id']}/confirm"
        r = rig.client.post(url, headers=headers)
        assert r.status_code == 200, r.text
        assert r.json()["confirmed_by"] == "T.Assess" and r.json()["confirmed_at"]
        assert rig.client.post(url, headers=headers).status_code == 409
        patient = rig.client.get(f"{V}/patients/{pid}", headers=headers).json()
        assert patient["range_of_motion"]["id"] == active["id"]
        # now a peak beyond the confirmed (active) range is refused, naming the finger
        r = rig.client.post(f"{V}/sessions", headers=headers, json=passive_start)
        assert r.status_code == 422 and "beyond the thumb's measured flexion" in r.text

        # The therapist measures the passive range with a goniometer (confirmed as entered);
        # with it, all three tests on all five fingers, in under two minutes.
        goniometer = {
            "flexion_rad": [1.4, 1.9, 1.9, 1.9, 1.4],
            "source": "goniometer, passive",
            "extension_rad": [0.2, 0.35, 0.3, 0.35, 0.2],
        }
        r = rig.client.post(f"{V}/patients/{pid}/range-of-motion", headers=headers, json=goniometer)
        assert r.status_code == 201 and r.json()["confirmed_by"] == "T.Assess", r.text
        confirmed = r.json()
        r = _start(rig, headers, pid)
        assert r.status_code == 201, r.text
        run = _wait_completed(rig, headers, r.json()["id"], 150.0)
        assert run["status"] == "completed", run
        assert _glove_seconds(rig, headers, run["id"]) < 120.0
        ranges = rig.client.get(f"{V}/patients/{pid}/range-of-motion", headers=headers).json()
        new = [x for x in ranges if x["run_id"] == run["id"]]
        assert sorted(x["source"] for x in new) == ["glove, active", "glove, passive"]
        assert all(x["confirmed_at"] is None for x in new)
        got = {x["source"]: x for x in new}
        # the glove takes the fingers no further than the confirmed range plus the margin
        for f_passive, f_confirmed in zip(
            got["glove, passive"]["flexion_rad"], confirmed["flexion_rad"], strict=True
        ):
            assert 0.8 < f_passive <= f_confirmed + 0.1 + 0.03
        index = rig.client.get(f"{V}/patients/{pid}/resistance", headers=headers).json()
        assert [x["finger"] for x in index] == ["thumb", "index", "middle", "ring", "little"]
        for x in index:
            assert x["run_id"] == run["id"] and x["method"] == "glove-resistance"
            assert x["velocity_n_m_s_rad"] > 0.0 and x["fast_kpa"] > x["slow_kpa"]
        assert _count(rig, ResistanceRecord, pid) == 5
        patient = rig.client.get(f"{V}/patients/{pid}", headers=headers).json()
        assert patient["range_of_motion"]["id"] == confirmed["id"]  # still the confirmed one


@pytest.mark.slow  # over 10 s: outside make test-fast
@pytest.mark.realtime
def test_an_assessments_telemetry_tells_the_patient_what_to_do_in_order(tmp_path: Path) -> None:
    """The instruction comes from the protocol running: flex, relax, extend, relax, each
    with its seconds counting down, then the passive test's name, with nothing to do."""
    with _assessment_rig(tmp_path, 4, "t.cue", "P-CUE") as (rig, headers, pid):
        r = rig.client.post(
            f"{V}/patients/{pid}/range-of-motion",
            headers=headers,
            json={
                "flexion_rad": [1.4, 1.9, 1.9, 1.9, 1.4],
                "extension_rad": [0.2, 0.35, 0.3, 0.35, 0.2],
                "source": "goniometer, passive",
            },
        )
        assert r.status_code == 201, r.text
        r = _start(rig, headers, pid, tests=["active_range", "passive_range"])
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        said: list[dict[str, Any] | None] = []
        with rig.client.websocket_connect(f"{V}/sessions/{run_id}/live", headers=headers) as ws:
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline:
                m = ws.receive_json()
                if m["type"] == "sample":
                    said.append(m["instruction"])
                    if m["instruction"] and m["instruction"]["test"] == "passive_range":
                        break
        stopped = rig.client.post(
            f"{V}/sessions/{run_id}/stop", headers=headers, json={"reason": "seen enough"}
        )
        assert stopped.status_code == 200, stopped.text

    assert all(x is not None for x in said), said  # from the first sample to the passive test
    active = [x for x in said if x is not None and x["test"] == "active_range"]
    parts: list[list[float]] = []
    actions: list[str] = []
    for x in active:
        if not actions or x["action"] != actions[-1]:
            actions.append(x["action"])
            parts.append([])
        parts[-1].append(x["remaining_s"])
    assert actions == ["flex", "relax", "extend", "relax"]
    for left, length in zip(parts, (4.0, 2.0, 4.0, 2.0), strict=True):
        assert all(0.0 < s <= length for s in left), left
        assert left == sorted(left, reverse=True)  # counting down, never back
        assert left[0] > length - 0.5 or left is parts[0]  # each part seen from its start
        assert left[-1] < 0.2  # and to its end
    passive = said[-1]
    assert passive == {"test": "passive_range", "action": None, "remaining_s": None}

"""Mirror mode through the API: takes uploaded (C3D, CSV), refused when corrupt with
nothing stored, previewed and deleted; mirror sessions from a take and from a real LSL
stream, on the simulated glove, ending with per-finger statistics like a passive one."""

from __future__ import annotations

import asyncio
import threading
import time
from datetime import datetime
from pathlib import Path

import httpx
import numpy as np
import pytest

from backend.app import create_app
from pamcore.parameters import FINGERS
from tests.api_helpers import api_rig, prepare
from tests.live_server import running
from tests.mirror_helpers import grasp_take_points, streaming_grasps, write_c3d
from tests.test_live import Server, _watch


def _upload(s: Server, path: Path, name: str = "grasp") -> tuple[int, dict[str, object]]:
    with path.open("rb") as f:
        r = s.http.post(
            f"/api/v1/patients/{s.patient_id}/takes",
            headers=s.auth,
            files={"file": (path.name, f, "application/octet-stream")},
            data={"name": name},
        )
    return r.status_code, r.json()


def _start_mirror(s: Server, station_id: int, **parameters: object) -> httpx.Response:
    return s.http.post(
        "/api/v1/sessions",
        headers=s.auth,
        json={
            "patient_id": s.patient_id,
            "station_id": station_id,
            "parameters": {"mode": "mirror", **parameters},
        },
    )


def test_takes_upload_refuse_preview_and_a_mirror_session_from_one(tmp_path: Path) -> None:
    settings, password, station_id = prepare(
        f"sqlite:///{tmp_path / 'p.db'}", tmp_path, unattended_pause_s=60.0
    )
    with running(create_app(settings)) as base, Server(base, password, station_id) as s:
        # A take is no live stream: the glove may play it 4 times faster than real time.
        r = s.http.patch(
            f"/api/v1/stations/{station_id}",
            headers=s.token("admin", password),
            json={"driver": {"type": "simulated", "speed": 4.0}},
        )
        assert r.status_code == 200, r.text
        # A live stream is not: refused, naming why.
        live = _start_mirror(s, station_id, source={"kind": "lsl", "name": "healthy-hand"})
        assert live.status_code == 409 and "faster than real time" in live.text, live.text
        # A grasp every 6 s, mapped onto 90 % of the range: within what the glove can give
        # (benchmarks/bench_mirror_take.py: faster grasps that deep saturate chamber A on
        # the 120 mm PAMs, and no controller then keeps up).
        points, _truth = grasp_take_points(12.0, 100.0, period_s=6.0)
        code, take = _upload(s, write_c3d(tmp_path / "grasp.c3d", points, 100.0))
        assert code == 201, take
        assert take["frames"] == 1200 and take["bad"] == []
        # A corrupt file: 400 with a sentence, and nothing stored.
        bad = tmp_path / "broken.c3d"
        bad.write_bytes(b"\x02\x50" + b"\x00" * 300)
        code, body = _upload(s, bad)
        assert code == 400 and isinstance(body["detail"], str) and body["detail"]
        wrong = tmp_path / "wrong.c3d"
        write_c3d(wrong, points, 100.0, labels=[f"M{i}" for i in range(16)])
        code, body = _upload(s, wrong)
        assert code == 400 and "WRIST" in str(body["detail"])
        takes = s.get(f"/api/v1/patients/{s.patient_id}/takes")
        assert [t["id"] for t in takes] == [take["id"]]
        preview = s.get(f"/api/v1/takes/{take['id']}")
        assert len(preview["t_s"]) <= 500 and max(a[1] for a in preview["angles_rad"]) > 1.5
        r = _start_mirror(s, station_id, source={"kind": "take", "take_id": take["id"]})
        assert r.status_code == 201, r.text
        run = s.wait_status(r.json()["id"], "completed", 30.0)
        stats = {f["finger"]: f for f in run["statistics"]}
        assert stats["index"]["samples"] > 1100
        # The control issue's goal: RMSE <= 0.05 rad against the mapped setpoint, every finger.
        assert all(f["rmse_rad"] <= 0.05 for f in stats.values()), {
            f: s["rmse_rad"] for f, s in stats.items()
        }
        assert stats["index"]["repetitions"] >= 2  # the take's grasps, reproduced by the glove
        assert s.http.delete(f"/api/v1/takes/{take['id']}", headers=s.auth).status_code == 204
        assert s.http.get(f"/api/v1/takes/{take['id']}", headers=s.auth).status_code == 404


@pytest.mark.realtime
@pytest.mark.slow
def test_a_live_lsl_stream_drives_a_mirror_session(tmp_path: Path) -> None:
    settings, password, station_id = prepare(
        f"sqlite:///{tmp_path / 'p.db'}", tmp_path, unattended_pause_s=60.0
    )
    # A grasp every 6 s to 1.5 rad: mapped onto the affected range, about 1.2 rad.
    with (
        streaming_grasps("pamdash-api", 6.0, 1.5) as name,
        running(create_app(settings)) as base,
        Server(base, password, station_id) as s,
    ):
        wrong = _start_mirror(s, station_id, source={"kind": "lsl", "name": "nothing"})
        assert wrong.status_code == 409 and "no LSL stream" in wrong.text
        r = _start_mirror(s, station_id, duration_s=8.0, source={"kind": "lsl", "name": name})
        assert r.status_code == 201, r.text
        run = s.wait_status(r.json()["id"], "completed", 30.0)
        index = next(f for f in run["statistics"] if f["finger"] == "index")
        smp = s.get(f"/api/v1/sessions/{r.json()['id']}/samples")
        desired = np.array(smp["desired_rad"], dtype=float)[:, 1]
        measured = np.array(smp["measured_rad"], dtype=float)[:, 1]
        events = s.get(f"/api/v1/sessions/{r.json()['id']}/events")
        assert not [e for e in events if e["latched"]], events
        assert desired.max() > 0.9  # the stream reached the loop, mapped into range
        # The finger follows the hand (0.18-0.34 rad RMS over runs: where the 10 s fall in
        # the 6 s grasp varies, and the twin's hysteresis makes it stick and catch up).
        assert index["reached_flexion_rad"] > 0.8 and index["rmse_rad"] < 0.45
        assert float(np.max(measured)) > 0.7 * float(np.max(desired))


@pytest.mark.realtime
@pytest.mark.slow
def test_a_source_dropout_pauses_the_session_and_a_person_resumes_it(tmp_path: Path) -> None:
    """The healthy hand's stream goes quiet: the loop holds, ramps to rest and pauses;
    REST and telemetry say ``paused`` with the reason, ``resume`` works once the stream
    is back, and the paused time is neither tracking time nor statistics."""
    settings, password, station_id = prepare(
        f"sqlite:///{tmp_path / 'p.db'}", tmp_path, unattended_pause_s=60.0
    )
    quiet = threading.Event()
    with (
        streaming_grasps("pamdash-drop", 6.0, 1.0, quiet) as name,  # one the glove follows
        running(create_app(settings)) as base,
        Server(base, password, station_id) as s,
    ):
        r = _start_mirror(s, station_id, duration_s=8.0, source={"kind": "lsl", "name": name})
        assert r.status_code == 201, r.text
        run_id = r.json()["id"]
        time.sleep(1.0)
        quiet.set()  # hold after 0.25 s, ramp after 1 s, at rest (paused) 2 s later
        watched = asyncio.run(_watch(base, run_id, s.auth, 6.0))
        paused = s.get(f"/api/v1/sessions/{run_id}")
        assert paused["status"] == "paused", paused
        assert "healthy hand" in paused["pause_reason"]
        statuses = [m for m in watched if m["type"] == "status"]
        assert statuses and statuses[-1]["status"] == "paused"
        assert "healthy hand" in statuses[-1]["reason"]
        assert [m for m in watched if m["type"] == "sample"][-1]["status"] == "paused"
        time.sleep(2.0)  # paused time does not run the session's clock down
        assert s.get(f"/api/v1/sessions/{run_id}")["status"] == "paused"
        quiet.clear()
        resumed = s.post(f"/api/v1/sessions/{run_id}/resume")
        assert resumed.status_code == 200 and resumed.json()["status"] == "running", resumed.text
        time.sleep(1.5)
        # Ended by a person (the glove catching up may also trip the supervisor: either way
        # the session ends with its statistics over the tracking time alone).
        s.post(f"/api/v1/sessions/{run_id}/stop")
        done = s.get(f"/api/v1/sessions/{run_id}")
        assert done["ended_at"] is not None and done["status"] in ("aborted", "faulted"), done
        wall = (
            datetime.fromisoformat(done["ended_at"]) - datetime.fromisoformat(done["started_at"])
        ).total_seconds()
        assert done["active_s"] > 2.0 and wall > done["active_s"] + 4.0  # paused > 4 s
        index = next(f for f in done["statistics"] if f["finger"] == "index")
        assert index["samples"] == pytest.approx(100 * done["active_s"], abs=2)


LAB_NAMES = ["RWRA", *(f"R{f}{k}" for f in ("THM", "IDX", "MID", "RNG", "LIT") for k in (1, 2, 3))]
LAB_TOML = b"""
wrist = "RWRA"

[fingers]        # MCP, PIP, DIP
thumb  = ["RTHM1", "RTHM2", "RTHM3"]
index  = ["RIDX1", "RIDX2", "RIDX3"]
middle = ["RMID1", "RMID2", "RMID3"]
ring   = ["RRNG1", "RRNG2", "RRNG3"]
little = ["RLIT1", "RLIT2", "RLIT3"]
"""


def test_a_lab_s_marker_set_is_uploaded_by_an_admin_and_chosen_at_upload(
    database_url: str, tmp_path: Path
) -> None:
    """Another lab's names: an admin uploads its TOML marker set, a therapist chooses it
    when uploading a take; the take answers with its marker noise, and a noisy one is
    flagged. Every refusal names the field and stores nothing."""
    with api_rig(database_url, tmp_path) as rig:
        c = rig.client
        _, t = rig.therapist("t.lab")
        patient = rig.patient(t, "P-LAB")
        admin = rig.admin()

        def upload_set(name: str, data: bytes, headers: dict[str, str]) -> httpx.Response:
            files = {"file": ("lab.toml", data, "application/toml")}
            return c.post("/api/v1/marker-sets", headers=headers, data={"name": name}, files=files)  # type: ignore[return-value]

        assert upload_set("lab", LAB_TOML, t).status_code == 403
        bad = upload_set("lab", LAB_TOML.replace(b"little", b"pinky"), admin)
        assert bad.status_code == 422 and "pinky" in bad.text
        assert bad.json()["detail"][0]["loc"] == ["body", "file"]
        broken = upload_set("lab", b"wrist = ", admin)
        assert broken.status_code == 422 and "not valid TOML" in broken.text
        made = upload_set("lab", LAB_TOML, admin)
        assert made.status_code == 201, made.text
        assert made.json()["markers"][:2] == ["RWRA", "RTHM1"]
        assert upload_set("lab", LAB_TOML, admin).status_code == 409
        assert upload_set("paper", LAB_TOML, admin).status_code == 409
        listed = c.get("/api/v1/marker-sets", headers=t).json()
        assert [(m["name"], m["shipped"]) for m in listed] == [("paper", True), ("lab", False)]

        points, _ = grasp_take_points(3.0, 100.0, noise_mm=1.0, seed=2)
        path = write_c3d(tmp_path / "lab.c3d", points, 100.0, labels=LAB_NAMES)

        def upload_take(**form: str) -> httpx.Response:
            with path.open("rb") as f:
                return c.post(
                    f"/api/v1/patients/{patient}/takes",
                    headers=t,
                    data=form,
                    files={"file": ("lab.c3d", f, "application/octet-stream")},
                )  # type: ignore[return-value]

        refused = upload_take()
        assert refused.status_code == 400 and "lacks marker(s) WRIST" in refused.text
        unknown = upload_take(marker_set="nope")
        assert unknown.status_code == 422 and unknown.json()["detail"][0]["loc"] == [
            "body",
            "marker_set",
        ]
        assert "paper, lab" in unknown.text
        assert c.get(f"/api/v1/patients/{patient}/takes", headers=t).json() == []
        take = upload_take(marker_set="lab")
        assert take.status_code == 201, take.text
        noise = take.json()["marker_noise_mm"]
        assert set(noise) == set(LAB_NAMES) and all(0.8 < v < 1.2 for v in noise.values())
        assert set(take.json()["angle_noise_rad"]) == set(FINGERS)
        assert any("marker noise above 0.5 mm" in b for b in take.json()["bad"])

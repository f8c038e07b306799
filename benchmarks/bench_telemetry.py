"""Live telemetry latency through the real server, with 1 and 20 WebSocket viewers.

The server (uvicorn, SQLite in a temporary directory) runs in a process of its own,
spawned by this one, so the viewers' load does not share its GIL; its control loop
runs, as always, in a process of its own below it. A passive session runs on the
station. For each phase (no viewer, then ``--viewers``, default 1 and 20, connected
at once from this process with ``websockets`` on asyncio) it collects for
``--duration`` seconds and prints:

* the latency of each ``sample`` message, ``time.perf_counter()`` at receipt minus the
  message's ``clock_s`` (the loop's ``perf_counter`` when it made the sample; both are
  CLOCK_MONOTONIC, comparable across processes of one machine): p50, p99, max; it
  includes waiting for the pump's next display period (up to 1/``telemetry_hz``);
* the messages received per second per viewer (sequence numbers skip by design: the
  pump sends only the newest sample of each display period), how many messages each
  viewer missed against the best-served viewer, and viewers dropped (closed early);
* the control loop's lateness in that phase (p50, p99, max) and its missed deadlines.

The loop's timing is read inside the server process only (nothing in ``backend/``
changes): the benchmark's server records ``late_s`` of every sample the session
runner drains from its :class:`~hardware.process.LoopProcess`, and asks the loop for
its cumulative :meth:`~hardware.process.LoopProcess.timing` (periods, missed) at the
phase boundaries, through two extra routes under ``/bench`` that only this
benchmark's server has.

Run: ``.venv/bin/python benchmarks/bench_telemetry.py [--duration 15] [--viewers 1,20]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import multiprocessing as mp
import os
import platform
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import uvicorn
import websockets
from websockets.exceptions import ConnectionClosed

from backend.app import SERVER_OPTIONS, create_app
from backend.sessions.service import LOOP_PERIOD_S
from backend.settings import Settings
from hardware.loop import LoopSample
from hardware.process import LoopProcess
from tests.api_helpers import PASSWORD, prepare
from tests.live_server import free_port

PERIOD_S = 8.0
"""One flexion-extension cycle of the benchmark's passive session, s."""


# -- the server, in a process of its own ------------------------------------------------


def _serve(settings: Settings, port: int) -> None:
    """The spawned server: the real app, plus ``/bench`` routes reading the loop's timing."""
    logging.basicConfig(level=logging.WARNING)
    lateness: list[tuple[float, float]] = []  # (clock_s, late_s) of every drained sample
    drain = LoopProcess.samples

    def samples(self: LoopProcess) -> list[LoopSample]:
        got = drain(self)
        lateness.extend((s.clock_s, s.late_s) for s in got)
        return got

    LoopProcess.samples = samples  # type: ignore[method-assign]
    app = create_app(settings)

    @app.get("/bench/lateness")
    def bench_lateness(start: float, end: float) -> list[float]:
        return [late for clock, late in list(lateness) if start <= clock < end]

    @app.get("/bench/timing/{run_id}")
    def bench_timing(run_id: int) -> dict[str, Any]:
        runner = app.state.sessions.runner(run_id)
        timing = None if runner is None else runner._proc.timing()
        return {} if timing is None else asdict(timing)

    uvicorn.run(app, host="127.0.0.1", port=port, log_level="warning", **SERVER_OPTIONS)


@dataclass
class Server:
    """A running benchmark server: its URL, an HTTP client, a therapist and a patient."""

    base: str
    station_id: int
    http: httpx.Client
    admin: dict[str, str] = field(default_factory=dict)
    auth: dict[str, str] = field(default_factory=dict)
    therapist_id: int = 0
    patient_ids: list[int] = field(default_factory=list)

    def token(self, username: str, password: str) -> dict[str, str]:
        r = self.http.post("/api/v1/auth/token", json={"username": username, "password": password})
        r.raise_for_status()
        return {"Authorization": f"Bearer {r.json()['access_token']}"}

    def add_patient(self, code: str) -> int:
        r = self.http.post(
            "/api/v1/patients",
            headers=self.auth,
            json={
                "code": code,
                "affected_side": "right",
                "finger_lengths_mm": [60.0, 75.0, 80.0, 75.0, 60.0],
            },
        )
        assert r.status_code == 201, r.text
        patient_id: int = r.json()["id"]
        self.patient_ids.append(patient_id)
        return patient_id

    def start_session(self, seconds: float) -> int:
        """A passive session lasting at least ``seconds`` on the station; its run id."""
        reps = math.ceil(seconds / PERIOD_S) + 2
        r = self.http.post(
            "/api/v1/sessions",
            headers=self.auth,
            json={
                "patient_id": self.patient_ids[0],
                "station_id": self.station_id,
                "parameters": {
                    "mode": "passive",
                    "peak_rad": 1.0,
                    "period_s": PERIOD_S,
                    "repetitions": reps,
                },
            },
        )
        assert r.status_code == 201, r.text
        run_id: int = r.json()["id"]
        # The loop process starts (a cold checkout first compiles the twin's kernels).
        deadline = time.monotonic() + 120.0
        while (
            self.http.get(f"/api/v1/sessions/{run_id}", headers=self.auth).json()["status"]
            != "running"
        ):
            if time.monotonic() > deadline:
                raise RuntimeError(f"session {run_id} did not start running")
            time.sleep(0.2)
        return run_id

    def stop_session(self, run_id: int) -> dict[str, Any]:
        r = self.http.post(f"/api/v1/sessions/{run_id}/stop", headers=self.auth)
        body: dict[str, Any] = r.json()
        return body

    def timing(self, run_id: int) -> dict[str, Any]:
        body: dict[str, Any] = self.http.get(f"/bench/timing/{run_id}").json()
        return body

    def lateness(self, start: float, end: float) -> list[float]:
        r = self.http.get("/bench/lateness", params={"start": start, "end": end})
        values: list[float] = r.json()
        return values


@contextmanager
def server(**overrides: Any) -> Iterator[Server]:
    """Migrate a fresh SQLite database, start the server in a spawned process, log in a
    therapist with one patient; stops the server (SIGTERM, graceful) on exit."""
    with tempfile.TemporaryDirectory(prefix="pamdash-bench-") as tmp:
        overrides.setdefault("unattended_pause_s", 3600.0)
        overrides.setdefault("hand_view_port", 0)
        overrides.setdefault("settle_heap", True)  # the product's default (tests' is off)
        settings, admin_password, station_id = prepare(
            f"sqlite:///{Path(tmp) / 'pamdash.db'}", Path(tmp), **overrides
        )
        port = free_port()
        proc = mp.get_context("spawn").Process(
            target=_serve, args=(settings, port), name="bench-server"
        )
        proc.start()
        base = f"http://127.0.0.1:{port}"
        http = httpx.Client(base_url=base, timeout=30.0)
        try:
            deadline = time.monotonic() + 60.0
            while True:
                try:
                    if http.get("/api/v1/health").status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                if time.monotonic() > deadline or not proc.is_alive():
                    raise RuntimeError("the benchmark server did not start")
                time.sleep(0.1)
            s = Server(base, station_id, http)
            s.admin = s.token("admin", admin_password)
            r = http.post(
                "/api/v1/users",
                headers=s.admin,
                json={
                    "username": "t.bench",
                    "full_name": "T Bench",
                    "role": "therapist",
                    "password": PASSWORD,
                },
            )
            assert r.status_code == 201, r.text
            s.therapist_id = r.json()["id"]
            s.auth = s.token("t.bench", PASSWORD)
            s.add_patient("P-BENCH-1")
            yield s
        finally:
            http.close()
            proc.terminate()
            proc.join(30.0)
            if proc.is_alive():
                proc.kill()
                proc.join()


# -- loop timing per phase -----------------------------------------------------------------


@dataclass
class LoopPhase:
    periods: int
    missed: int
    samples: int
    p50_ms: float
    p99_ms: float
    max_ms: float

    def row(self) -> str:
        return (
            f"loop {self.periods:>5} periods ({self.samples} samples)  lateness p50 "
            f"{self.p50_ms:6.3f} ms  p99 {self.p99_ms:6.3f} ms  max {self.max_ms:7.3f} ms"
            f"  missed {self.missed}"
        )


class LoopWatch:
    """The loop's timing between :meth:`begin` and :meth:`end` (one phase)."""

    def __init__(self, srv: Server, run_id: int) -> None:
        self.srv, self.run_id = srv, run_id
        self.start = 0.0
        self.before: dict[str, Any] = {}

    def begin(self) -> None:
        self.before = self.srv.timing(self.run_id)
        self.start = time.perf_counter()

    def end(self) -> LoopPhase:
        stop = time.perf_counter()
        after = self.srv.timing(self.run_id)
        time.sleep(0.2)  # the pump drains the loop's samples every display period
        late = np.asarray(self.srv.lateness(self.start, stop) or [0.0]) * 1e3
        p50, p99 = np.percentile(late, [50, 99])
        return LoopPhase(
            periods=int(after["periods"] - self.before["periods"]),
            missed=int(after["missed"] - self.before["missed"]),
            samples=len(late),
            p50_ms=float(p50),
            p99_ms=float(p99),
            max_ms=float(late.max()),
        )


# -- viewers -------------------------------------------------------------------------------


@dataclass
class ViewerLog:
    latencies_s: list[float] = field(default_factory=list)
    closed_early: int | None = None
    """The close code if the server closed the stream before the end of the phase."""


async def _viewer(
    url: str, headers: dict[str, str], ready: asyncio.Event, window: list[float], log: ViewerLog
) -> None:
    async with websockets.connect(url, additional_headers=headers, max_queue=None) as ws:
        ready.set()
        while True:
            try:
                remaining = window[1] - time.perf_counter() if window else 1.0
                if remaining <= 0:
                    return
                raw = await asyncio.wait_for(ws.recv(), remaining)
            except TimeoutError:
                return
            except ConnectionClosed as exc:
                log.closed_early = exc.rcvd.code if exc.rcvd else -1
                return
            now = time.perf_counter()
            if not window or now < window[0]:
                continue
            message = json.loads(raw)
            if message["type"] == "sample":
                log.latencies_s.append(now - message["clock_s"])


async def _watch(srv: Server, run_id: int, viewers: int, seconds: float) -> list[ViewerLog]:
    url = srv.base.replace("http", "ws", 1) + f"/api/v1/sessions/{run_id}/live"
    logs = [ViewerLog() for _ in range(viewers)]
    ready = [asyncio.Event() for _ in range(viewers)]
    window: list[float] = []  # [start, end] once every viewer is connected
    tasks = [
        asyncio.create_task(_viewer(url, srv.auth, r, window, log))
        for r, log in zip(ready, logs, strict=True)
    ]
    await asyncio.wait_for(asyncio.gather(*(r.wait() for r in ready)), 30.0)
    await asyncio.sleep(0.5)  # past the replayed last message and the connection burst
    start = time.perf_counter()
    window.extend((start, start + seconds))
    await asyncio.gather(*tasks)
    return logs


@dataclass
class Phase:
    viewers: int
    seconds: float
    loop: LoopPhase
    logs: list[ViewerLog]

    def rows(self) -> list[str]:
        head = f"{self.viewers:>2} viewer(s), {self.seconds:g} s:"
        if not self.logs:
            return [f"{head} no telemetry measured", "   " + self.loop.row()]
        counts = [len(v.latencies_s) for v in self.logs]
        lat = np.asarray([x for v in self.logs for x in v.latencies_s]) * 1e3
        p50, p99 = np.percentile(lat, [50, 99])
        rates = np.asarray(counts) / self.seconds
        dropped = [v.closed_early for v in self.logs if v.closed_early is not None]
        behind = max(counts) - min(counts)
        return [
            f"{head} {lat.size} samples  latency p50 {p50:6.2f} ms  p99 {p99:6.2f} ms  "
            f"max {lat.max():7.2f} ms",
            f"   received {rates.mean():.2f} msg/s per viewer (min {rates.min():.2f}, max "
            f"{rates.max():.2f}); worst viewer {behind} messages behind the best; "
            f"dropped viewers {len(dropped)}{(' codes ' + str(dropped)) if dropped else ''}",
            "   " + self.loop.row(),
        ]


def run(duration_s: float, viewer_counts: list[int], telemetry_hz: float) -> list[Phase]:
    phases: list[Phase] = []
    total = duration_s * (len(viewer_counts) + 1) + 10.0 * len(viewer_counts) + 10.0
    with server(telemetry_hz=telemetry_hz) as srv:
        run_id = srv.start_session(total)
        time.sleep(2.0)  # past the loop's start-up
        watch = LoopWatch(srv, run_id)
        for n in [0, *viewer_counts]:
            watch.begin()
            logs = [] if n == 0 else asyncio.run(_watch(srv, run_id, n, duration_s))
            if n == 0:
                time.sleep(duration_s)
            phases.append(Phase(n, duration_s, watch.end(), logs))
            for row in phases[-1].rows():
                print(row, flush=True)
            time.sleep(1.0)
        end = srv.stop_session(run_id)
        print(f"session {run_id}: {end.get('status')} ({end.get('end_reason')})")
    return phases


def machine() -> str:
    return (
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0, help="seconds per phase")
    parser.add_argument("--viewers", default="1,20", help="viewer counts, comma-separated")
    parser.add_argument("--telemetry-hz", type=float, default=50.0)
    args = parser.parse_args()
    counts = [int(n) for n in args.viewers.split(",")]
    print(f"{machine()}; loop {1 / LOOP_PERIOD_S:g} Hz, telemetry {args.telemetry_hz:g} Hz")
    run(args.duration, counts, args.telemetry_hz)


if __name__ == "__main__":
    main()

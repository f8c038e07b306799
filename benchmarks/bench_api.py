"""The scheduling API under an open-loop load, with a session running on the station.

The server runs as in ``bench_telemetry.py`` (uvicorn in a spawned process of its
own, SQLite in a temporary directory, the control loop in its own process below it),
with a passive session running on the first station; the admin adds a second
station, the therapist two patients (assigned to the therapist, their creator).
A therapist's bearer token then drives, from this process (``httpx.AsyncClient`` on
asyncio), ``--rate`` requests per second for ``--duration`` seconds, sent at fixed
times whatever the responses (open loop): of every five, two
``POST /api/v1/bookings`` at fresh 30-minute slots (never clashing: each slot is
used once, on alternate patients and stations), two ``GET /api/v1/bookings?day=…``
of a day already booked, one ``PATCH /api/v1/bookings/{id}`` moving a booking to a
fresh slot (a POST instead while none is free to move).

It prints the latency of each kind, measured from the request's scheduled time (so
a client or server falling behind shows, not hides), p50/p99/max, the throughput
achieved, the status codes (any other than 201/200 is an error; a 5xx a bug), and
the control loop's lateness without and with the load (see ``bench_telemetry.py``).

Run: ``.venv/bin/python benchmarks/bench_api.py [--duration 20] [--rate 100]``.
"""

from __future__ import annotations

import argparse
import asyncio
import time
from collections import Counter, deque
from dataclasses import dataclass
from datetime import UTC, date, datetime, timedelta
from typing import Any

import httpx
import numpy as np
from bench_telemetry import LoopWatch, machine, server

SLOT = timedelta(minutes=30)
SLOTS_PER_DAY = 16  # 08:00 to 16:00 UTC
FIRST_DAY = date(2027, 1, 4)
PARAMETERS = {"mode": "passive", "peak_rad": 1.0, "period_s": 25.0, "repetitions": 10}


def slot(k: int) -> tuple[datetime, datetime]:
    """The ``k``-th slot of the benchmark's calendar (each used once)."""
    day = FIRST_DAY + timedelta(days=k // SLOTS_PER_DAY)
    start = datetime(day.year, day.month, day.day, 8, tzinfo=UTC) + SLOT * (k % SLOTS_PER_DAY)
    return start, start + SLOT


@dataclass
class Result:
    kind: str
    status: int  # 0: no response (transport error or timeout)
    latency_s: float  # from the scheduled send time to the response
    detail: str = ""


class Load:
    def __init__(self, patients: list[int], stations: list[int]) -> None:
        self.patients, self.stations = patients, stations
        self.next_slot = 0
        self.movable: deque[int] = deque()  # booked ids not being moved right now
        self.results: list[Result] = []

    def fresh_slot(self) -> tuple[int, datetime, datetime]:
        k = self.next_slot
        self.next_slot += 1
        return (k, *slot(k))

    async def post(self, client: httpx.AsyncClient) -> httpx.Response:
        k, starts, ends = self.fresh_slot()
        r = await client.post(
            "/api/v1/bookings",
            json={
                "patient_id": self.patients[k % len(self.patients)],
                "station_id": self.stations[k % len(self.stations)],
                "starts_at": starts.isoformat(),
                "ends_at": ends.isoformat(),
                "parameters": PARAMETERS,
            },
        )
        if r.status_code == 201:
            self.movable.append(r.json()["id"])
        return r

    async def get(self, client: httpx.AsyncClient) -> httpx.Response:
        day = slot(max(self.next_slot - 1, 0))[0].date()
        return await client.get("/api/v1/bookings", params={"day": day.isoformat()})

    async def patch(self, client: httpx.AsyncClient, booking_id: int) -> httpx.Response:
        _, starts, ends = self.fresh_slot()
        r = await client.patch(
            f"/api/v1/bookings/{booking_id}",
            json={"starts_at": starts.isoformat(), "ends_at": ends.isoformat()},
        )
        if r.status_code == 200:
            self.movable.append(booking_id)
        return r

    async def one(self, client: httpx.AsyncClient, i: int, due: float) -> None:
        op = i % 5
        kind = "GET" if op in (1, 3) else "PATCH" if op == 4 and self.movable else "POST"
        try:
            if kind == "GET":
                r = await self.get(client)
            elif kind == "PATCH":
                r = await self.patch(client, self.movable.popleft())
            else:
                r = await self.post(client)
        except httpx.HTTPError as exc:
            self.results.append(Result(kind, 0, time.perf_counter() - due, repr(exc)))
            return
        detail = "" if r.status_code < 300 else r.text[:200]
        self.results.append(Result(kind, r.status_code, time.perf_counter() - due, detail))

    async def drive(self, base: str, headers: dict[str, str], rate: float, seconds: float) -> float:
        """Send ``rate`` requests/s for ``seconds``; the wall time until the last answer."""
        limits = httpx.Limits(max_connections=1000, max_keepalive_connections=1000)
        async with httpx.AsyncClient(
            base_url=base, headers=headers, timeout=30.0, limits=limits
        ) as client:
            tasks = []
            t0 = time.perf_counter() + 0.1
            for i in range(round(rate * seconds)):
                due = t0 + i / rate
                delay = due - time.perf_counter()
                if delay > 0:
                    await asyncio.sleep(delay)
                tasks.append(asyncio.create_task(self.one(client, i, due)))
            await asyncio.gather(*tasks)
            return time.perf_counter() - t0


def report(results: list[Result], wall_s: float, seconds: float) -> None:
    ok = {"POST": 201, "GET": 200, "PATCH": 200}
    for kind in ("POST", "GET", "PATCH", "all"):
        rs = [r for r in results if kind in ("all", r.kind)]
        if not rs:
            continue
        lat = np.asarray([r.latency_s for r in rs]) * 1e3
        p50, p99 = np.percentile(lat, [50, 99])
        print(
            f"{kind:<5} {len(rs):>5} requests  latency p50 {p50:7.2f} ms  p99 {p99:7.2f} ms"
            f"  max {lat.max():8.2f} ms"
        )
    good = sum(1 for r in results if r.status == ok[r.kind])
    print(
        f"sent {len(results)} in {seconds:g} s ({len(results) / seconds:.1f}/s scheduled); "
        f"all answered after {wall_s:.2f} s: {len(results) / wall_s:.1f} requests/s, "
        f"{good / wall_s:.1f} successful/s"
    )
    codes = Counter((r.kind, r.status) for r in results)
    print("status codes: " + ", ".join(f"{k} {s}: {n}" for (k, s), n in sorted(codes.items())))
    errors = [r for r in results if r.status != ok[r.kind]]
    server_errors = [r for r in errors if r.status >= 500 or r.status == 0]
    print(f"errors {len(errors)} (5xx or no answer: {len(server_errors)})")
    for r in errors[:5]:
        print(f"  e.g. {r.kind} {r.status}: {r.detail}")


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="seconds of load")
    parser.add_argument("--rate", type=float, default=100.0, help="requests per second")
    parser.add_argument(
        "--baseline", type=float, default=10.0, help="seconds of loop timing before the load"
    )
    args = parser.parse_args()
    print(f"{machine()}; {args.rate:g} requests/s for {args.duration:g} s")
    with server() as srv:
        r = srv.http.post("/api/v1/stations", headers=srv.admin, json={"name": "Bench station 2"})
        assert r.status_code == 201, r.text
        stations = [srv.station_id, int(r.json()["id"])]
        srv.add_patient("P-BENCH-2")
        run_id = srv.start_session(args.baseline + args.duration + 30.0)
        time.sleep(2.0)  # past the loop's start-up
        watch = LoopWatch(srv, run_id)
        watch.begin()
        time.sleep(args.baseline)
        print(f"no load, {args.baseline:g} s: " + watch.end().row(), flush=True)
        load = Load(srv.patient_ids, stations)
        watch.begin()
        wall = asyncio.run(load.drive(srv.base, srv.auth, args.rate, args.duration))
        print(f"API load, {wall:.1f} s: " + watch.end().row(), flush=True)
        report(load.results, wall, args.duration)
        run: dict[str, Any] = srv.http.get(f"/api/v1/sessions/{run_id}", headers=srv.auth).json()
        print(f"session {run_id} during the load: {run['status']}")
        srv.stop_session(run_id)


if __name__ == "__main__":
    main()

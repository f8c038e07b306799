"""Overload beside a running session (issue 13): viewers, a flood of reads, and an
unauthenticated flood of large bodies and bogus logins; the stop must stay fast.

The server runs as in ``bench_telemetry.py`` (uvicorn in a spawned process, SQLite in
a temporary directory, the control loop in its own process below it), a passive session
on the station. Each phase lasts ``--duration`` seconds:

1. ``quiet``: ``--viewers`` (20) telemetry viewers only;
2. ``reads``: the viewers, plus ``--rate`` (100) authenticated GETs per second sent open
   loop (at fixed times whatever the answers), alternately ``/stations`` and
   ``/bookings?day=…``;
3. ``flood``: all of that, plus an unauthenticated flood: ``--flooders`` (8) clients in
   a loop each, half posting a ``--body-mb`` (40) MB JSON array to ``/patients`` (a
   ``Content-Length`` the server can refuse before reading), half posting bogus logins.

Throughout each phase, an emergency stop by station every 0.5 s through the API and,
0.25 s after each, one on the stop line (``backend.sessions.stop_line``), each from a
process of its own (the first faults the session; the rest are the harmless repeats a
panicking person makes), timed from send to answer. Between phases the session is reset
and resumed. Printed per phase: telemetry latency p50/p99/max and viewers dropped, the
GETs' latency from their scheduled time and their status codes, both stops' latency
p50/p99/max and status codes, the flood's status codes, and the control loop's lateness
and missed deadlines.

The viewers run in this process, the GETs, the flood and the stops in processes of their
own, all from one address: the server's per-address rate limit (``--rate-limit``, the
default 20/s; 0 turns it off) sees them as one client.

Run: ``.venv/bin/python benchmarks/bench_overload.py [--duration 15] [--rate-limit 20]``.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime

import httpx
import numpy as np
from bench_telemetry import LoopWatch, Phase, Server, _watch, machine, server

from backend.settings import Settings

BURST_S = 2.0
"""The reads' first seconds, when the rate limiter lets each client address's burst
(60 requests) through at once."""


@dataclass
class Timed:
    """Requests' latencies, status codes (0: no answer) and when each was sent, from the
    start of its load."""

    latencies_s: list[float] = field(default_factory=list)
    codes: list[int] = field(default_factory=list)
    sent_s: list[float] = field(default_factory=list)
    late_s: list[float] = field(default_factory=list)
    """How late each request left its schedule (open-loop loads)."""

    def add(self, latency_s: float, status: int, sent_s: float = 0.0) -> None:
        self.latencies_s.append(latency_s)
        self.codes.append(status)
        self.sent_s.append(sent_s)

    def extend(self, other: Timed) -> None:
        self.latencies_s += other.latencies_s
        self.codes += other.codes
        self.sent_s += other.sent_s
        self.late_s += other.late_s

    def row(self, name: str) -> str:
        if not self.latencies_s:
            return f"   {name}: none"
        ms = np.asarray(self.latencies_s) * 1e3
        p50, p99 = np.percentile(ms, [50, 99])
        by_code = np.asarray(self.codes)
        codes = ", ".join(
            f"{code or 'no answer'}×{n} (p50 {np.percentile(ms[by_code == code], 50):.0f}, "
            f"p99 {np.percentile(ms[by_code == code], 99):.0f} ms)"
            for code, n in sorted(Counter(self.codes).items())
        )
        steady = (np.asarray(self.sent_s) >= BURST_S) & (by_code == 200)
        if self.late_s and steady.any():  # past the address's burst, which the limiter allows
            codes += f"; 200 sent after {BURST_S:g} s: p99 {np.percentile(ms[steady], 99):.0f} ms"
        late = (
            f"; sent late by p50 {np.percentile(self.late_s, 50) * 1e3:.0f} ms, max "
            f"{max(self.late_s) * 1e3:.0f} ms"
            if self.late_s
            else ""
        )
        return (
            f"   {name}: {ms.size} requests  p50 {p50:7.2f} ms  p99 {p99:7.2f} ms  "
            f"max {ms.max():8.2f} ms  [{codes}]{late}"
        )


def _stops(url: str, auth: dict[str, str], seconds: float, offset_s: float) -> Timed:
    """An emergency stop at ``url`` every 0.5 s from ``offset_s``, timed from send to
    answer (blocking: a person's one request at a time)."""
    os.setpriority(os.PRIO_PROCESS, 0, 0)  # a worker may have run a niced load before
    out = Timed()
    with httpx.Client(timeout=30.0, headers=auth) as client:
        end = time.perf_counter() + seconds
        time.sleep(offset_s)
        while time.perf_counter() < end:
            t0 = time.perf_counter()
            try:
                r = client.post(url)
                out.add(time.perf_counter() - t0, r.status_code)
            except httpx.TransportError:
                out.add(time.perf_counter() - t0, 0)
            time.sleep(max(0.0, 0.5 - (time.perf_counter() - t0)))
    return out


async def _reads(base: str, auth: dict[str, str], rate: float, seconds: float, out: Timed) -> None:
    """``rate`` GETs per second at fixed times (open loop, as far as this process keeps up:
    ``out.late_s`` is how late each was sent), latency from sending."""
    day = datetime.now(UTC).date().isoformat()
    paths = ["/api/v1/stations", f"/api/v1/bookings?day={day}"]
    limits = httpx.Limits(max_connections=200, max_keepalive_connections=200)
    async with httpx.AsyncClient(
        base_url=base, timeout=30.0, headers=auth, limits=limits
    ) as client:

        async def one(k: int, scheduled: float) -> None:
            sent = time.perf_counter()
            out.late_s.append(sent - scheduled)
            try:
                r = await client.get(paths[k % 2])
                out.add(time.perf_counter() - sent, r.status_code, sent - start)
            except httpx.TransportError:
                out.add(time.perf_counter() - sent, 0, sent - start)

        start = time.perf_counter()
        tasks = []
        for k in range(int(rate * seconds)):
            scheduled = start + k / rate
            await asyncio.sleep(max(0.0, scheduled - time.perf_counter()))
            tasks.append(asyncio.create_task(one(k, scheduled)))
        await asyncio.gather(*tasks)


async def _flood(base: str, flooders: int, body_mb: float, seconds: float, out: Timed) -> None:
    """Unauthenticated clients in a loop: large JSON bodies and bogus logins."""
    body = b"[" + b"0," * int(body_mb * 1e6 / 2) + b"0]"
    end = time.perf_counter() + seconds

    async def flooder(k: int) -> None:
        async with httpx.AsyncClient(base_url=base, timeout=30.0) as client:
            n = 0
            while time.perf_counter() < end:
                t0 = time.perf_counter()
                try:
                    if k % 2 == 0:
                        r = await client.post(
                            "/api/v1/patients",
                            content=body,
                            headers={"Content-Type": "application/json"},
                        )
                    else:
                        r = await client.post(
                            "/api/v1/auth/token",
                            json={"username": f"bogus{k}-{n}", "password": "guess"},
                        )
                    out.add(time.perf_counter() - t0, r.status_code)
                except httpx.TransportError:
                    out.add(time.perf_counter() - t0, 0)
                    await asyncio.sleep(0.05)
                n += 1

    await asyncio.gather(*(flooder(k) for k in range(flooders)))


@dataclass
class Overload:
    name: str
    phase: Phase
    stops: Timed
    """By station, through the API."""
    line_stops: Timed
    """By station, on the stop line."""
    reads: Timed
    flood: Timed


def _load(
    kind: str, base: str, auth: dict[str, str], args: argparse.Namespace, seconds: float
) -> Timed:
    """One kind of load, run in a process of its own (so that this process's viewers and
    the stops' process are measured without the load's client work in their way). The
    flood at ``--flood-nice``: an attacker's clients run on other computers, and here
    their own work (sending 40 MB again and again) would otherwise take the two cores
    that the server has. The reads measure the API, at the server's priority."""
    os.setpriority(os.PRIO_PROCESS, 0, args.flood_nice if kind == "flood" else 0)
    out = Timed()
    if kind == "reads":
        asyncio.run(_reads(base, auth, args.rate / args.read_clients, seconds, out))
    else:
        asyncio.run(_flood(base, args.flooders, args.body_mb, seconds, out))
    return out


async def _phase(
    srv: Server,
    run_id: int,
    name: str,
    args: argparse.Namespace,
    pool: ProcessPoolExecutor,
    line: str,
) -> Overload:
    watch = LoopWatch(srv, run_id)
    watch.begin()
    seconds = args.duration + 1.0
    loop = asyncio.get_running_loop()
    reading = ["reads"] * args.read_clients if name != "quiet" else []
    kinds = reading + (["flood"] if name == "flood" else [])
    loads = [
        loop.run_in_executor(pool, _load, kind, srv.base, srv.auth, args, seconds) for kind in kinds
    ]
    by_api = f"{srv.base}/api/v1/stations/{srv.station_id}/emergency-stop"
    by_line = f"{line}/stations/{srv.station_id}/emergency-stop"
    stopping = [
        loop.run_in_executor(pool, _stops, url, srv.auth, seconds, offset)
        for url, offset in ((by_api, 0.0), (by_line, 0.25))
    ]
    logs = await _watch(srv, run_id, args.viewers, args.duration)
    stops, line_stops = await asyncio.gather(*stopping)
    reads, flood = Timed(), Timed()
    for kind, timed in zip(kinds, await asyncio.gather(*loads), strict=True):
        (reads if kind == "reads" else flood).extend(timed)
    return Overload(
        name, Phase(args.viewers, args.duration, watch.end(), logs), stops, line_stops, reads, flood
    )


def _warm(seconds: float) -> None:
    """Nothing, for ``seconds``: each of the pool's processes starts (imports) before the
    phases, not in one."""
    time.sleep(seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0, help="seconds per phase")
    parser.add_argument("--viewers", type=int, default=20)
    parser.add_argument("--rate", type=float, default=100.0, help="authenticated GETs/s")
    parser.add_argument(
        "--read-clients", type=int, default=2, help="processes sending the GETs, each its share"
    )
    parser.add_argument("--flooders", type=int, default=8)
    parser.add_argument("--body-mb", type=float, default=40.0)
    parser.add_argument(
        "--rate-limit",
        type=float,
        default=Settings.model_fields["rate_limit_per_s"].default,
        help="the server's per-address limit, requests/s (0: off)",
    )
    parser.add_argument(
        "--flood-nice",
        type=int,
        default=10,
        help="niceness of the flood's client process (0: the server's own priority)",
    )
    args = parser.parse_args()
    print(
        f"{machine()}; {args.viewers} viewers, {args.rate:g} GET/s from {args.read_clients} "
        f"processes, {args.flooders} "
        f"flooders ({args.body_mb:g} MB bodies, bogus logins), rate limit "
        f"{args.rate_limit:g}/s per address; flood's clients at nice {args.flood_nice}"
    )
    spawn = mp.get_context("spawn")
    with (
        server(rate_limit_per_s=args.rate_limit, stop_line=True, stop_port=0) as srv,
        ProcessPoolExecutor(args.read_clients + 3, mp_context=spawn) as pool,
    ):
        list(pool.map(_warm, [1.0] * (args.read_clients + 3)))
        me = srv.http.get("/api/v1/auth/me", headers=srv.auth).json()
        line = f"http://127.0.0.1:{me['stop_line_port']}"
        run_id = srv.start_session(4 * (args.duration + 15.0))
        time.sleep(2.0)
        for name in ("quiet", "reads", "flood"):
            result = asyncio.run(_phase(srv, run_id, name, args, pool, line))
            print(f"{name}:", flush=True)
            for row in result.phase.rows():
                print("   " + row)
            print(result.stops.row("emergency stop (API)"))
            print(result.line_stops.row("emergency stop (line)"))
            print(result.reads.row("GETs"))
            print(result.flood.row("flood"), flush=True)
            time.sleep(2.0)  # the limiter's bucket refills; the stops' audit rows land
            for verb in ("reset", "resume"):
                srv.http.post(f"/api/v1/sessions/{run_id}/{verb}", headers=srv.auth)
        end = srv.stop_session(run_id)
        print(f"session {run_id}: {end.get('status')} ({end.get('end_reason')})")


if __name__ == "__main__":
    main()

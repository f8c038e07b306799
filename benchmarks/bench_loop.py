"""Control-loop timing on the simulated glove in real time, and emergency-stop latency.

For each rate (100 Hz, 1 kHz) and each load:

* ``idle``: nothing else running;
* ``processes``: two CPU-bound processes (both cores busy), as another program would;
* ``thread``: one CPU-bound Python thread in the loop's own process, as a busy web
  server or 3D view in the same program would be (the GIL's case);

and for each of the two ways to host the loop, a thread of the program
(``ControlLoop.start``) or a process of its own (``LoopProcess``; the loads
then run in the parent), it runs the passive protocol with RBFNNO-ff for
``--duration`` seconds and prints the lateness of each period's start against its
absolute deadline (p50, p99, max) and the deadlines missed. Then, at 100 Hz, it
presses the emergency stop ``--stops`` times from another thread and prints the
time until the glove's valves are told to vent.

Run: ``.venv/bin/python benchmarks/bench_loop.py [--duration 60]``.
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import os
import platform
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from hardware.clock import MonotonicClock
from hardware.config import SimulatedGloveConfig
from hardware.drivers.simulated import SimulatedGlove
from hardware.loop import ControlLoop
from hardware.process import LoopProcess, LoopSpec
from hardware.safety import SafetyLimits, SafetySupervisor
from pamcore.controllers import ControllerSetup, make_controller
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory


def burn(stop: threading.Event | None = None) -> None:
    """Spin the CPU with Python bytecode until ``stop`` (or for ever, in a process)."""
    x = 0
    while stop is None or not stop.is_set():
        x = (x * 31 + 7) % 1_000_003


def _burn_process() -> None:
    burn()


@contextmanager
def load(kind: str) -> Iterator[None]:
    if kind == "idle":
        yield
        return
    if kind == "processes":
        procs = [multiprocessing.Process(target=_burn_process, daemon=True) for _ in range(2)]
        for p in procs:
            p.start()
        try:
            yield
        finally:
            for p in procs:
                p.terminate()
                p.join()
        return
    stop = threading.Event()
    t = threading.Thread(target=burn, args=(stop,), daemon=True)
    t.start()
    try:
        yield
    finally:
        stop.set()
        t.join()


def make_loop(period_s: float) -> tuple[ControlLoop, SimulatedGlove, SafetySupervisor]:
    clock = MonotonicClock()
    glove = SimulatedGlove(SimulatedGloveConfig(), clock)
    glove.connect()
    traj = PassiveTrajectory(period_s=10.0)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, period_s))
    sup = SafetySupervisor(glove, clock=clock, period_s=period_s)
    loop = ControlLoop(glove, make_controller("rbfnno-ff", setup), traj, sup, period_s, clock)
    return loop, glove, sup


def timing(rate_hz: float, kind: str, duration_s: float) -> str:
    loop, _, sup = make_loop(1.0 / rate_hz)
    loop.warm_up()
    with load(kind):
        time.sleep(0.5)
        loop.run(duration_s)
    t = loop.timing()
    faulted = f", safety: {sup.fault.alarm.value}" if sup.fault else ""
    return (
        f"{rate_hz:>6.0f} Hz {kind:<10} thread   periods {t.periods:>6}  lateness p50 "
        f"{t.p50_s * 1e3:6.3f} ms  p99 {t.p99_s * 1e3:6.3f} ms  max {t.max_s * 1e3:7.3f} ms"
        f"  missed {t.missed}{faulted}"
    )


def timing_in_process(rate_hz: float, kind: str, duration_s: float) -> str:
    period = 1.0 / rate_hz
    traj = PassiveTrajectory(period_s=10.0)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, period))
    proc = LoopProcess(
        LoopSpec(SimulatedGloveConfig(), "rbfnno-ff", setup, traj, SafetyLimits(), period)
    )
    proc.start()
    with load(kind):
        time.sleep(duration_s)
        proc.samples()
    proc.stop()
    t = proc.final_timing
    assert t is not None
    return (
        f"{rate_hz:>6.0f} Hz {kind:<10} process  periods {t.periods:>6}  lateness p50 "
        f"{t.p50_s * 1e3:6.3f} ms  p99 {t.p99_s * 1e3:6.3f} ms  max {t.max_s * 1e3:7.3f} ms"
        f"  missed {t.missed}"
    )


def estop_latency(stops: int) -> str:
    loop, glove, sup = make_loop(0.01)
    loop.start()
    rng = np.random.default_rng(0)
    latencies = []
    try:
        time.sleep(1.0)
        for _ in range(stops):
            time.sleep(0.05 + 0.1 * rng.random())
            done = threading.Event()
            start = time.perf_counter()

            def press(start: float = start, done: threading.Event = done) -> None:
                sup.emergency_stop("benchmark")
                done.set()

            threading.Thread(target=press).start()
            while True:
                a, b = glove.commanded_kpa
                if not (np.any(a) or np.any(b)) and sup.faulted:
                    break
            latencies.append(time.perf_counter() - start)
            done.wait()
            sup.reset("benchmark")
    finally:
        loop.stop()
    lat = np.array(latencies) * 1e3
    p50, p99 = np.percentile(lat, [50, 99])
    return (
        f"emergency stop → vent at 100 Hz, {stops} presses: p50 {p50:.3f} ms"
        f"  p99 {p99:.3f} ms  max {lat.max():.3f} ms (period 10 ms)"
    )


def main() -> None:
    logging.basicConfig(level=logging.CRITICAL)  # the alarms raised on purpose are not news
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--stops", type=int, default=200)
    parser.add_argument("--rates", default="100,1000")
    parser.add_argument("--loads", default="idle,processes,thread")
    parser.add_argument("--hosts", default="thread,process")
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, {args.duration:g} s per run"
    )
    for rate in (float(r) for r in args.rates.split(",")):
        for kind in args.loads.split(","):
            for host in args.hosts.split(","):
                run = timing if host == "thread" else timing_in_process
                print(run(rate, kind, args.duration), flush=True)
    print(estop_latency(args.stops), flush=True)


if __name__ == "__main__":
    main()

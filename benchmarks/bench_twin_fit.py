"""``pamdash twin fit`` on a 5-minute identification recording: wall time (goal < 60 s).

The identification protocol (272 s of samples at 100 Hz) is recorded on the paper twin
through the safety supervisor, as ``pamdash bench identify`` does, and written as the
session samples CSV. Then the fit is timed as the CLI runs it: reading the CSV, the fit
(five fingers on one thread per CPU, at most five), writing the plant TOML. The numba
kernels are compiled (or loaded from their cache) before the clock starts. The load
average is printed: the machine is shared.

Run: ``.venv/bin/python benchmarks/bench_twin_fit.py``.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from backend.cli import main as pamdash


def main() -> None:
    from pamcore.identification import read_recording  # noqa: PLC0415
    from pamcore.plant import pack_parameters, replay_commands, replay_pressures  # noqa: PLC0415
    from pamcore.plant_config import PlantConfig  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        samples = Path(tmp) / "identification.csv"
        t0 = time.perf_counter()
        assert pamdash(["bench", "identify", "--samples", str(samples)]) == 0
        print(f"recording the protocol through the supervisor: {time.perf_counter() - t0:.1f} s")
        t0 = time.perf_counter()
        read_recording(samples)
        read_s = time.perf_counter() - t0
        # Compile (or load from the cache) the replay kernels before the clock starts.
        p = pack_parameters(PlantConfig.paper_twin())[:1]
        z, t = np.zeros((3, 1)), np.linspace(0.0, 0.02, 3)
        replay_commands(p, t, z, z, 4, z.copy(), np.zeros((3, 1, 2)))
        replay_pressures(p, t, z, z, 4, z.copy())
        load = os.getloadavg()[0]
        argv = ["twin", "fit", str(samples), "--out", str(Path(tmp) / "fit.toml")]
        t0, c0 = time.perf_counter(), time.process_time()
        assert pamdash(argv) == 0
        total, cpu = time.perf_counter() - t0, time.process_time() - c0
        print(
            f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python "
            f"{platform.python_version()}, load average {load:.1f} at the start"
        )
        print(f"read {samples.stat().st_size / 1e6:.1f} MB CSV: {read_s:.2f} s")
        print(
            f"pamdash twin fit, end to end: {total:.1f} s wall (goal < 60 s), {cpu:.1f} s CPU "
            "over all threads"
        )


if __name__ == "__main__":
    main()

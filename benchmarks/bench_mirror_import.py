"""Importing a mirror-mode take: a 60 s, 200 Hz C3D of the paper's 16 markers.

Writes the take first with ezc3d (a grasp every 2 s, 0.2 mm marker noise, a
few occlusions short and long), then times :func:`hardware.takes.read_c3d` on
it (validation, ezc3d, gap filling, angles), from the file and from bytes, and
:func:`~hardware.takes.check_c3d` alone. Goal: under 1 s.

Run: ``.venv/bin/python benchmarks/bench_mirror_import.py [--duration 60] [--rate 200]``.
Figures go into ``docs/mirror.md`` ("Measured") by hand, with the machine and date.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from hardware.takes import check_c3d, read_c3d
from pamcore.mirror import PAPER_MARKERS
from tests.mirror_helpers import grasp_take_points, write_c3d


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="take length, s")
    parser.add_argument("--rate", type=float, default=200.0, help="frame rate, Hz")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()

    points, truth = grasp_take_points(args.duration, args.rate, noise_mm=0.2, seed=1)
    n = points.shape[0]
    residuals = np.zeros((n, len(PAPER_MARKERS.names)))
    rng = np.random.default_rng(2)
    for _ in range(40):  # occlusions of 10-60 frames on random markers
        m = int(rng.integers(1, 16))
        start = int(rng.integers(0, n - 60))
        residuals[start : start + int(rng.integers(10, 60)), m] = -1.0
    with tempfile.TemporaryDirectory() as tmp:
        path = write_c3d(Path(tmp) / "take.c3d", points, args.rate, residuals=residuals)
        data = path.read_bytes()
        read_c3d(path)  # warm up: imports ezc3d, fills caches
        from_file, from_bytes, validate = [], [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            take = read_c3d(path)
            from_file.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            read_c3d(data, name="upload.c3d")
            from_bytes.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            check_c3d(data)
            validate.append(time.perf_counter() - t0)
    ok = np.isfinite(take.angles_rad)
    err = np.degrees(np.sqrt(np.mean((take.angles_rad[ok] - truth[ok]) ** 2)))
    print(
        f"take: {args.duration:g} s at {args.rate:g} Hz = {n} frames x 16 markers, "
        f"{len(data) / 1e6:.2f} MB, 40 occlusions"
    )
    print(
        f"read_c3d from a file : median {statistics.median(from_file) * 1e3:.1f} ms, "
        f"min {min(from_file) * 1e3:.1f} ms  (goal < 1000 ms)"
    )
    print(f"read_c3d from bytes  : median {statistics.median(from_bytes) * 1e3:.1f} ms")
    print(f"  of which check_c3d : median {statistics.median(validate) * 1e3:.2f} ms")
    print(
        f"result: {len(take.bad)} gaps left, {take.notes[0]}; angle RMS error "
        f"{err:.2f} deg (0.2 mm noise)"
    )
    print(
        f"machine: {platform.processor() or platform.machine()}, {platform.system()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )


if __name__ == "__main__":
    main()

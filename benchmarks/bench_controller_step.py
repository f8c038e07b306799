"""Cost of one controller step for five fingers, as the real-time loop calls it.

``Controller.step`` from Python (inputs converted, the compiled kernel, the chamber split),
the way ``hardware.loop.ControlLoop`` calls it every period, timed over many calls after a
warm-up that compiles the kernel; per controller, the median and the 99th percentile of
batches of 1000 calls.

Run: ``.venv/bin/python benchmarks/bench_controller_step.py``. Figures go into
``docs/performance.md`` by hand, with the machine and date.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from pamcore.controllers import ControllerSetup, make_controller
from pamcore.parameters import N_FINGERS
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples, trajectory_named

BATCH = 1000
BATCHES = 200


def per_step_us(name: str) -> tuple[float, float]:
    traj = trajectory_named("passive")
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, 0.01))
    controller = make_controller(name, setup)
    rng = np.random.default_rng(0)
    theta = rng.uniform(0.0, 1.2, (BATCH, N_FINGERS))
    zeros = np.zeros(N_FINGERS)
    desired = np.full(N_FINGERS, 0.6)
    for k in range(BATCH):  # warm-up: compiles the kernel
        controller.step(theta[k], zeros, desired, zeros, zeros, 0.01)
    batches = []
    for _ in range(BATCHES):
        start = time.perf_counter()
        for k in range(BATCH):
            controller.step(theta[k], zeros, desired, zeros, zeros, 0.01)
        batches.append((time.perf_counter() - start) / BATCH * 1e6)
    return float(np.median(batches)), float(np.percentile(batches, 99))


def main() -> None:
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    for name in ("pamdash", "rbfnno"):
        median, p99 = per_step_us(name)
        print(
            f"{name:8s} step, five fingers: median {median:.1f} µs, p99 {p99:.1f} µs "
            f"(batches of {BATCH})"
        )


if __name__ == "__main__":
    main()

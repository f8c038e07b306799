"""Mirror mode: a healthy-hand sample arriving over LSL → the affected hand's setpoint.

A real LSL outlet in this process, a loop process (simulated glove, 100 Hz) following it.
Each trial pushes a step; its latency is the loop's clock at the first period whose
setpoint moved (``LoopSample.clock_s``) minus the push time (both ``time.perf_counter``,
CLOCK_MONOTONIC). That is the transport and scheduling part; the smoothing filter adds
its stated delay on top for a slow movement (printed beside).

    .venv/bin/python benchmarks/bench_mirror_latency.py --trials 60
"""

from __future__ import annotations

import argparse
import time
import uuid

import numpy as np
import pylsl  # type: ignore[import-untyped]

from hardware.config import SimulatedGloveConfig
from hardware.mirror import LslSourceSpec, MirrorSpec
from hardware.process import LoopProcess, LoopSpec
from hardware.safety import SafetyLimits
from pamcore.controllers import ControllerSetup
from pamcore.mirror import LowPassFilter, MirrorMapping
from pamcore.parameters import table2_arrays
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--cutoff-hz", type=float, default=4.0)
    args = parser.parse_args()
    name = f"bench-{uuid.uuid4().hex[:8]}"
    outlet = pylsl.StreamOutlet(
        pylsl.StreamInfo(name, "FingerAngles", 5, 100.0, pylsl.cf_float32, name)
    )
    flex, ext = table2_arrays()
    traj = PassiveTrajectory(peak_rad=flex * 0.9, period_s=10.0)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, 0.01))
    mapping = MirrorMapping(np.full(5, 2.5), np.full(5, 0.3), flex, ext)
    spec = LoopSpec(
        SimulatedGloveConfig(),
        "rbfnno",
        setup,
        traj,
        SafetyLimits(),
        0.01,
        mirror=MirrorSpec(LslSourceSpec(name=name), mapping, cutoff_hz=args.cutoff_hz),
    )
    proc = LoopProcess(spec)
    proc.start()
    latencies = []
    level = 0.0
    try:
        for _ in range(40):  # settle at rest, source live
            outlet.push_sample([level] * 5)
            time.sleep(0.01)
        proc.samples()
        for _ in range(args.trials):
            before = proc.samples()
            last = before[-1].desired_rad[1] if before else 0.0
            level = 1.0 if level == 0.0 else 0.0
            pushed = time.perf_counter()
            outlet.push_sample([level] * 5)
            seen = None
            deadline = pushed + 1.0
            while seen is None and time.perf_counter() < deadline:
                if time.perf_counter() - pushed > 0.01:  # a stream keeps streaming
                    outlet.push_sample([level] * 5)
                for s in proc.samples():
                    if s.clock_s >= pushed and abs(s.desired_rad[1] - last) > 1e-4:
                        seen = s.clock_s
                        break
                time.sleep(0.0005)
            if seen is not None:
                latencies.append(seen - pushed)
            for _ in range(30):  # let it settle near the new level
                outlet.push_sample([level] * 5)
                time.sleep(0.01)
    finally:
        proc.stop()
    lat = np.array(latencies) * 1e3
    delay_ms = LowPassFilter(args.cutoff_hz).delay_s * 1e3
    print(
        f"{len(lat)} of {args.trials} steps seen; LSL sample → setpoint moved: "
        f"p50 {np.percentile(lat, 50):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, "
        f"max {lat.max():.2f} ms; the filter's stated delay at {args.cutoff_hz:g} Hz: "
        f"{delay_ms:.1f} ms (on top, for a slow movement)"
    )


if __name__ == "__main__":
    main()

"""Mirror mode from a take: how well pamdash's controller follows it, by the take's speed
and how much of the patient's range it uses.

A grasp take (Figure 19's shape, ``tests.mirror_helpers.grasp``) at a given period is
mapped, as a mirror session maps a take (``backend.mirror.service.playback``: the take's
own range onto ``fraction`` of the patient's, Table 2's here), and played through the
supervised loop on the simulated glove over the paper twin (virtual clock). Printed per
finger: the RMSE against the mapped setpoint over the whole take, and the share of periods
with chamber A commanded at its 180 kPa cap, where the glove gives all it has.

    .venv/bin/python benchmarks/bench_mirror_take.py --seconds 30
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
from tqdm import tqdm

from hardware.broadcast import Subscription
from hardware.loop import LoopSample
from hardware.safety import SafetyLimits
from hardware.supervised import virtual_rig
from pamcore.controllers import ControllerSetup, make_controller
from pamcore.mirror import MirrorMapping
from pamcore.parameters import CHAMBER_A_MAX_KPA, FINGERS, table2_arrays
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import RecordedTrajectory
from tests.mirror_helpers import grasp

DT_S = 0.01


class _Samples(Subscription[LoopSample]):
    def __init__(self) -> None:
        super().__init__(1)
        self.error: list[np.ndarray] = []
        self.command_a: list[np.ndarray] = []

    def put(self, item: LoopSample) -> None:
        self.error.append(item.error_rad)
        self.command_a.append(item.command_a_kpa)


def run(period_s: float, fraction: float, seconds: float, seed: int) -> tuple[np.ndarray, ...]:
    """RMSE ``(5,)`` rad and the share of periods at chamber A's cap ``(5,)``."""
    plant = PlantConfig.paper_twin()
    flex, ext = table2_arrays()
    t = np.arange(0.0, seconds, DT_S)
    mcp, pip = grasp(t, period_s)
    healthy = mcp + pip
    neutral = np.percentile(healthy, 1.0, axis=0)
    mapping = MirrorMapping(
        healthy.max(axis=0) - neutral,
        np.zeros(5),
        flex * fraction,
        ext * fraction,
        healthy_neutral_rad=neutral,
    )
    trajectory = RecordedTrajectory(t, mapping.map(healthy), rate_hz=1.0 / DT_S, cutoff_hz=4.0)
    setup = ControllerSetup(
        pam_model(plant), desired_samples(trajectory, DT_S), flexion_rad=flex, extension_rad=ext
    )
    limits = SafetyLimits(flexion_limit_rad=flex, extension_limit_rad=ext)
    rig = virtual_rig(
        make_controller("pamdash", setup), trajectory, limits, DT_S, plant=plant, seed=seed
    )
    rec = _Samples()
    rig.loop.samples.attach(rec)
    rig.loop.warm_up()
    rig.loop.run(seconds - DT_S)
    if rig.supervisor.history:
        raise SystemExit(f"an alarm: {rig.supervisor.history[0].message}")
    err = np.array(rec.error)
    at_cap = np.array(rec.command_a) >= CHAMBER_A_MAX_KPA - 0.5
    return np.sqrt(np.mean(err * err, axis=0)), at_cap.mean(axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--periods", default="3,4,6", help="grasp periods, s")
    parser.add_argument("--fractions", default="0.6,0.75,0.9", help="share of the range")
    args = parser.parse_args()
    periods = [float(p) for p in args.periods.split(",")]
    fractions = [float(f) for f in args.fractions.split(",")]
    cases = list(itertools.product(periods, fractions))
    print(f"{'period s':>8} {'range':>6}  RMSE rad ({', '.join(FINGERS)})   chamber A at 180 kPa")
    for period, fraction in tqdm(cases, desc="takes", unit="take"):
        rmse, cap = run(period, fraction, args.seconds, args.seed)
        tqdm.write(
            f"{period:8.1f} {fraction:6.2f}  "
            + " ".join(f"{x:.3f}" for x in rmse)
            + "   "
            + " ".join(f"{x:4.0%}" for x in cap)
        )


if __name__ == "__main__":
    main()

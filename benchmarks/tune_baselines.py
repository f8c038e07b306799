"""One tuning procedure, applied alike to every baseline (PID, fuzzy PID, BP-PID).

For each baseline, every gain it has (PID: kp, ki, kd; fuzzy PID: its base gains and the
ranges its rules move them by; BP-PID: the largest gains its network may output) is
multiplied by one common factor g from a log grid (¼ to 64). Each candidate runs the
paper sine (Section 4.3) for 200 s on the paper twin; a candidate is admissible if no
finger's stable-window (last 20 s) error above 1 Hz exceeds 0.03 rad RMS (the twin's
ringing criterion); the best admissible g is the one with the lowest stable mean error,
averaged over the five fingers. The procedure never lowers a baseline's gains below the
shipped ones unless that makes it better, so it cannot weaken a baseline.

Run: ``.venv/bin/python benchmarks/tune_baselines.py`` (a few minutes). It prints the grid
and the winner per baseline; ``docs/results.md`` reports them.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any

import numpy as np

from pamcore.controllers import Controller, ControllerSetup
from pamcore.controllers.bpnn import BpnnSettings, make_bpnn
from pamcore.controllers.fuzzy_pid import FuzzyPidSettings, make_fuzzy_pid
from pamcore.controllers.pid import PidSettings, make_pid
from pamcore.metrics import high_passed_rms
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.simulation import simulate
from pamcore.tracking import desired_samples, trajectory_named

GRID = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
GAINS: dict[str, tuple[Any, Any, tuple[str, ...]]] = {
    "pid": (make_pid, PidSettings(), ("kp", "ki", "kd")),
    "fuzzy-pid": (
        make_fuzzy_pid,
        FuzzyPidSettings(),
        ("kp0", "ki0", "kd0", "dkp_range", "dki_range", "dkd_range"),
    ),
    "bpnn": (make_bpnn, BpnnSettings(), ("kp_max", "ki_max", "kd_max")),
}
DURATION_S = 200.0
DT_S = 0.01


def score(controller: Controller, plant: PlantConfig) -> tuple[float, float]:
    """(mean stable error over the fingers, worst error above 1 Hz), rad."""
    run = simulate(controller, plant, trajectory_named("paper-sine"), DURATION_S, DT_S)
    stable = run.t_s > run.t_s[-1] - 20.0
    err = (run.desired_rad - run.measured_rad)[stable]
    return float(np.abs(err).mean()), float(high_passed_rms(err, DT_S).max())


def main() -> None:
    plant = PlantConfig.paper_twin()
    setup = ControllerSetup(pam_model(plant), desired_samples(trajectory_named("paper-sine"), DT_S))
    for name, (factory, base, gains) in GAINS.items():
        names = {f.name for f in fields(base)}
        assert set(gains) <= names
        best: tuple[float, float] | None = None
        for g in GRID:
            settings = replace(base, **{k: getattr(base, k) * g for k in gains})
            mean, hf = score(factory(setup, settings), plant)
            admissible = hf <= 0.03
            print(
                f"{name:9s} x{g:<5g} mean {mean:.4f} rad, above 1 Hz {hf:.4f} rad"
                f"{'' if admissible else '  (rings)'}"
            )
            if admissible and (best is None or mean < best[1]):
                best = (g, mean)
        if best is None:
            print(f"{name}: no admissible factor")
        else:
            print(f"{name}: best factor x{best[0]:g}, stable mean error {best[1]:.4f} rad")


if __name__ == "__main__":
    main()

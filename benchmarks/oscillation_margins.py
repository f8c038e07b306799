"""How close each controller comes to the supervisor's oscillation thresholds on the twin.

Runs the passive protocol through the safety supervisor (``bench tracking --supervised``'s
rig) and replays each run's tracking errors and driven chambers' pressures through the
supervisor's own detector (``hardware.oscillation``, thresholds out of reach), printing
per controller the largest 1.5 s RMS above 1 Hz it saw against the thresholds, and the
alarms the supervisor raised. The "never trips / must trip" table of ``docs/safety.md``
comes from this::

    python benchmarks/oscillation_margins.py [--duration 500] [--controller NAME ...]
        [--family N]

``--family N`` runs pamdash's controller instead on N hands of the robustness family
(``pamcore.robustness.varied_plant``, seed 0), through the supervisor.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from hardware.oscillation import OscillationDetector
from hardware.safety import SafetyLimits
from hardware.supervised import run_supervised
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.plant_config import PlantConfig
from pamcore.robustness import varied_plant
from pamcore.simulation import TrackingRun
from pamcore.tracking import TrackingExperiment

RUNS: dict[str, tuple[str, dict[str, float]]] = {
    "pamdash": ("pamdash", {}),
    "pid": ("pid", {}),
    "fuzzy-pid": ("fuzzy-pid", {}),
    "bpnn": ("bpnn", {}),
    "rbfnno": ("rbfnno", {}),
    "rbfnno gamma=4800": ("rbfnno", {"gamma": 4800.0}),
}


def largest_window_rms(run: TrackingRun, dt_s: float) -> tuple[FloatArray, FloatArray]:
    """The largest 1.5 s RMS above 1 Hz the supervisor's detector sees over ``run``: per
    finger for the tracking error ``(5,)`` rad, and per chamber ``(5, 2)`` kPa, a chamber
    watched only while it was driven (its last command above zero), as the supervisor
    watches it."""
    detector = OscillationDetector(np.full(3 * N_FINGERS, 1e300), dt_s)  # out of reach
    error = run.desired_rad - run.measured_rad
    last = np.vstack([np.zeros((1, N_FINGERS, 2)), run.pressure_cmd_kpa[:-1]])
    pressure = np.where(last > 0.0, run.pressure_kpa, np.nan)
    largest = np.zeros(3 * N_FINGERS)
    x = np.empty(3 * N_FINGERS)
    for k in range(error.shape[0]):
        x[:N_FINGERS] = error[k]
        x[N_FINGERS : 2 * N_FINGERS] = pressure[k, :, 0]
        x[2 * N_FINGERS :] = pressure[k, :, 1]
        detector.update(x)
        np.maximum(largest, detector.rms, out=largest)
    return largest[:N_FINGERS], largest[N_FINGERS:].reshape(2, N_FINGERS).T


def family(hands: int, duration_s: float) -> None:
    """pamdash's controller on ``hands`` hands of the robustness family, supervised."""
    rng = np.random.default_rng(0)
    print(
        f"{platform.node()}, {time.strftime('%Y-%m-%d')}: pamdash on {hands} hands of the "
        f"robustness family, passive protocol, {duration_s:g} s each, supervised"
    )
    latched_hands = 0
    for k in range(hands):
        plant = varied_plant(PlantConfig.paper_twin(), rng)
        experiment = TrackingExperiment("pamdash", plant, "passive", duration_s, 0.01, seed=k)
        result = run_supervised(experiment)
        error, pressure = largest_window_rms(result.run, 0.01)
        kinds = sorted({e.alarm.value for _, e in result.alarms})
        latched = [e for _, e in result.alarms if e.latched]
        latched_hands += bool(latched)
        run = result.run
        past = np.maximum(
            run.true_angle_rad - run.desired_rad.max(axis=0),
            run.desired_rad.min(axis=0) - run.true_angle_rad,
        ).max()
        print(
            f"  hand {k:>2}: error {error.max():.4f} rad, chamber A {pressure[:, 0].max():.2f} "
            f"kPa, B {pressure[:, 1].max():.2f} kPa; true angle past the prescription "
            f"{max(past, 0.0):.3f} rad; events {len(result.alarms)} {kinds}"
            f"{'; LATCHED ' + latched[0].message if latched else ''}"
        )
    print(f"hands with a latched alarm: {latched_hands} of {hands}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=500.0, help="simulated s")
    parser.add_argument("--controller", action="append", choices=list(RUNS), default=None)
    parser.add_argument("--family", type=int, default=0, help="hands of the robustness family")
    args = parser.parse_args()
    if args.family > 0:
        family(args.family, args.duration)
        return
    limits = SafetyLimits()
    print(
        f"{platform.node()}, {time.strftime('%Y-%m-%d')}: passive protocol (25 s cycle), "
        f"{args.duration:g} s, supervised; thresholds {limits.oscillation_error_rad:g} rad, "
        f"{limits.oscillation_pressure_kpa:g} kPa"
    )
    for label in args.controller or list(RUNS):
        name, settings = RUNS[label]
        experiment = TrackingExperiment(
            name, PlantConfig.paper_twin(), "passive", args.duration, 0.01, settings=settings
        )
        result = run_supervised(experiment, limits)
        error, pressure = largest_window_rms(result.run, 0.01)
        free_error, free_pressure = largest_window_rms(experiment.run(), 0.01)
        latched = [(t, e) for t, e in result.alarms if e.latched]
        first = f"{latched[0][1].alarm.value} at {latched[0][0]:.2f} s" if latched else "none"
        print(f"\n{label}: loop {result.run.wall_s:.1f} s wall; latched: {first}")
        print(
            f"  largest 1.5 s RMS above 1 Hz, supervised (to the end, vented or not): "
            f"error {error.max():.4f} rad ({FINGERS[int(error.argmax())]}), "
            f"chamber A {pressure[:, 0].max():.2f} kPa, "
            f"B {pressure[:, 1].max():.2f} kPa"
        )
        print(
            f"  the same, unsupervised (compiled bench): error {free_error.max():.4f} rad, "
            f"chamber A {free_pressure[:, 0].max():.2f} kPa, "
            f"B {free_pressure[:, 1].max():.2f} kPa"
        )
        for i, finger in enumerate(FINGERS):
            print(
                f"  {finger:<7} error {error[i]:.4f} rad  A {pressure[i, 0]:6.2f} kPa  "
                f"B {pressure[i, 1]:6.2f} kPa"
            )
        for t, e in result.alarms[:8]:
            print(f"  {t:8.2f} s {e.alarm.value:<16} {e.message}")


if __name__ == "__main__":
    main()

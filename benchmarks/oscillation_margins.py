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
(``pamcore.robustness.varied_plant``, seed 0), through the supervisor. ``--active`` runs
active sessions instead (2 repetitions to 1 rad, 2 s movements, 0.5 s holds, as
``tests/test_active_api.py``) on simulated patients of several voluntary strengths, three
noise seeds each, and prints the largest 1.5 s RMS above 1 Hz of the tracking error as
the supervisor watches it (a finger the plan vents not watched, one the glove may not
pull back at most 0.05 rad ahead: ``SafetySupervisor.check_frame``) and of the raw error,
with whether the raw error alone would trip the detector. ``--active --family N`` runs them
on N hands of the robustness family instead of the paper twin (three repetitions, one noise
seed per hand) and prints, per session, what latched and how many fingers were vented as
pushing back (``patient_resists``).
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from tqdm import tqdm

from hardware.active import ActiveSpec
from hardware.clock import VirtualClock
from hardware.config import SimulatedGloveConfig, SimulatedPatientConfig
from hardware.drivers.simulated import SimulatedGlove
from hardware.loop import LoopSample
from hardware.oscillation import OscillationDetector
from hardware.safety import UNPULLED_LEAD_RAD, SafetyLimits
from hardware.supervised import active_virtual_rig, run_supervised
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.plant import pam_model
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
    error = run.desired_rad - run.measured_rad
    last = np.vstack([np.zeros((1, N_FINGERS, 2)), run.pressure_cmd_kpa[:-1]])
    pressure = np.where(last > 0.0, run.pressure_kpa, np.nan)
    x = np.concatenate([error, pressure[:, :, 0], pressure[:, :, 1]], axis=1)
    largest = largest_rms(x, dt_s)
    return largest[:N_FINGERS], largest[N_FINGERS:].reshape(2, N_FINGERS).T


def largest_rms(x: FloatArray, dt_s: float) -> FloatArray:
    """The largest 1.5 s RMS above 1 Hz the supervisor's detector sees on each column of
    ``x`` ``(n, channels)`` (NaN: not watched then)."""
    detector = OscillationDetector(np.full(x.shape[1], 1e300), dt_s)  # out of reach
    largest = np.zeros(x.shape[1])
    for row in x:
        detector.update(np.ascontiguousarray(row))
        np.maximum(largest, detector.rms, out=largest)
    return largest


def trips(x: FloatArray, threshold: float, dt_s: float) -> bool:
    """Whether the detector at ``threshold`` trips on any column of ``x`` ``(n, channels)``."""
    detector = OscillationDetector(np.full(x.shape[1], threshold), dt_s)
    return any(detector.update(np.ascontiguousarray(row)) for row in x)


def watched_error(samples: list[LoopSample]) -> tuple[FloatArray, FloatArray]:
    """An active session's tracking error ``(n, 5)``, raw and as the supervisor watches it.
    The plan's ceilings are read from each sample: assistance 0 is a finger the plan vents;
    outside the release chamber B is forbidden (the grasp, the wait)."""
    raw = np.array([s.error_rad for s in samples])
    vented = np.array([s.assistance == 0.0 for s in samples])
    unpulled = np.array([s.active is not None and s.active.phase != "releasing" for s in samples])
    watched = np.where(unpulled[:, None], np.maximum(raw, -UNPULLED_LEAD_RAD), raw)
    return raw, np.where(vented, np.nan, watched)


def active_session(
    plant: PlantConfig, capacity: float, seed: int, repetitions: int
) -> tuple[list[LoopSample], list[str], int]:
    """One active session on ``plant`` with a patient of ``capacity`` N·m: its samples,
    the messages of what latched, and how many times a finger was vented as pushing back."""
    patient = SimulatedPatientConfig(flexion_capacity_n_m=capacity, fatigue_time_constant_s=1e5)
    glove = SimulatedGlove(SimulatedGloveConfig(patient=patient, seed=seed), VirtualClock(), plant)
    spec = ActiveSpec.on_model(
        pam_model(PlantConfig.paper_twin()),
        np.ones(N_FINGERS),
        repetitions,
        movement_s=2.0,
        hold_s=0.5,
        start_after_s=3.0,
    )
    rig = active_virtual_rig(glove, spec)
    samples = rig.run(4.0 + 4.0 * repetitions)
    history = rig.supervisor.history
    latched = [e.message for e in history if e.latched]
    return samples, latched, sum(e.alarm.value == "patient_resists" for e in history)


def active_family(hands: int, capacities: list[float]) -> None:
    """Active sessions on ``hands`` hands of the robustness family (seed 0)."""
    print(
        f"{platform.node()}, {time.strftime('%Y-%m-%d')}: active sessions (3 repetitions to "
        f"1 rad, 2 s movements, 0.5 s holds) on {hands} hands of the robustness family, "
        "pamdash's controller, supervised"
    )
    rng = np.random.default_rng(0)
    plants = [varied_plant(PlantConfig.paper_twin(), rng) for _ in range(hands)]
    latched_sessions = vented_sessions = 0
    rows = []
    for k, plant in enumerate(tqdm(plants, desc="hands", unit="hand")):
        for capacity in capacities:
            _, latched, vented = active_session(plant, capacity, k, 3)
            latched_sessions += bool(latched)
            vented_sessions += vented > 0
            rows.append(
                f"  hand {k} {capacity:4.2f} N·m: fingers vented as pushing back {vented}; "
                f"latched: {latched[0] if latched else 'none'}"
            )
    print("\n".join(rows))
    n = hands * len(capacities)
    print(
        f"sessions that latched: {latched_sessions} of {n}; with a finger vented as "
        f"pushing back: {vented_sessions} of {n}"
    )


def active(capacities: list[float], seeds: int) -> None:
    """Active sessions on patients of ``capacities`` N·m, ``seeds`` noise seeds each."""
    threshold = SafetyLimits().oscillation_error_rad
    print(
        f"{platform.node()}, {time.strftime('%Y-%m-%d')}: active sessions (2 repetitions to "
        f"1 rad, 2 s movements, 0.5 s holds), pamdash's controller, supervised; "
        f"threshold {threshold:g} rad"
    )
    rows = []
    for capacity in tqdm(capacities, desc="patients", unit="patient"):
        for seed in range(seeds):
            samples, latched, _ = active_session(PlantConfig.paper_twin(), capacity, seed, 2)
            raw, watched = watched_error(samples)
            seen, unclipped = largest_rms(watched, 0.01).max(), largest_rms(raw, 0.01).max()
            rows.append(
                f"  {capacity:4.2f} N·m seed {seed}: lead {-np.nanmin(raw):.2f} rad; watched "
                f"{seen:.4f} rad, raw {unclipped:.4f} rad (raw alone trips: "
                f"{'yes' if trips(raw, threshold, 0.01) else 'no'}); "
                f"latched: {latched[0] if latched else 'none'}"
            )
    print("\n".join(rows))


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
    parser.add_argument("--active", action="store_true", help="active sessions instead")
    args = parser.parse_args()
    if args.active and args.family > 0:
        active_family(args.family, [0.0, 0.03, 0.05, 0.1])
        return
    if args.active:
        active([0.0, 0.03, 0.05, 0.08, 0.1, 0.15, 0.2], 3)
        return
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

"""Re-derive the paper twin's calibrated fields: the finger loads and the finger damping.

1. **Finger stiffness, from Table 2** (closed form,
   :func:`pamcore.calibration.calibrate_finger_load`):
   a quasi-static inflation of chamber A to 180 kPa ends on the rising branch of the
   hysteresis loop, with the chamber half the valve's dead band below the command; the
   finger's flexion stiffness is what stops the PAM there at Table 2's flexion. Likewise
   chamber B at 60 kPa and Table 2's extension.
2. **Finger damping, from the paper's statement that RBFNNO converges without
   oscillating** (Section 4.3, Figure 17): the viscous damping of finger and glove is the
   loop's only damping once the PAM bends a finger, and below a threshold the paper's
   RBFNNO (its settings, dt = 0.01 s) rings on the 120 mm PAMs. The threshold is found by
   bisection on the passive protocol (the tracking error above 1 Hz, RMS, over the last
   10 cycles, against 0.03 rad); the twin takes twice it, so that the paper's gains
   keep a factor of two of margin, as a working rig must.

Everything else in ``paper-twin.toml`` is a stated estimate (``docs/plant.md``).

Run: ``.venv/bin/python benchmarks/calibrate_twin.py`` (about 2 minutes). It prints the
values and the TOML lines; paste them into ``pamcore/data/paper-twin.toml``.
"""

from __future__ import annotations

import argparse

import numpy as np

from pamcore.calibration import fit_table2_load
from pamcore.metrics import high_passed_rms
from pamcore.parameters import FINGERS
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import TrackingExperiment

LONG_PAMS = slice(1, 4)
RINGING_RAD = 0.03


def ringing_rad(plant: PlantConfig, damping_per_inertia: float, duration_s: float) -> float:
    """The 120 mm PAMs' worst high-passed error with the paper's RBFNNO, rad."""
    fingers = tuple(
        f.model_copy(update={"finger_damping_n_m_s_rad": damping_per_inertia * inertia})
        for f, inertia in zip(plant.fingers, total_inertia(plant), strict=True)
    )
    run = TrackingExperiment(
        "rbfnno", PlantConfig(plant.rig, fingers), "passive", duration_s, 0.01
    ).run()
    stable = run.t_s > run.t_s[-1] - 250.0
    err = (run.desired_rad - run.measured_rad)[stable]
    return float(high_passed_rms(err, 0.01)[LONG_PAMS].max())


def total_inertia(plant: PlantConfig) -> np.ndarray:
    """PAM (Eq. 21 at θ = 0) plus finger inertia per finger, kg·m²."""
    return np.asarray(
        pam_model(plant).mass_length2_kg_m2 / 20.0 + plant.column("finger_inertia_kg_m2")
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="s per bisection run")
    parser.add_argument("--steps", type=int, default=7, help="bisection steps")
    args = parser.parse_args()
    plant = fit_table2_load(PlantConfig.paper_twin())
    print("step 1, finger stiffness from Table 2 (N·m/rad):")
    for name, f in zip(FINGERS, plant.fingers, strict=True):
        print(
            f"  {name:7s} flexion {f.finger_flexion_stiffness_n_m_rad:.6g}  "
            f"extension {f.finger_extension_stiffness_n_m_rad:.6g}"
        )
    # Damping per unit inertia (1/s): one time constant J/c for every finger, so the
    # shorter fingers are not made numerically stiff by a damping sized for the longer.
    low, high = 50.0, 1000.0
    print("step 2, bisection on finger damping / inertia (1/s):")
    for _ in range(args.steps):
        mid = float(np.sqrt(low * high))
        rms = ringing_rad(plant, mid, args.duration)
        print(
            f"  {mid:7.1f} 1/s: high-passed error {rms:.4f} rad "
            f"({'rings' if rms > RINGING_RAD else 'steady'})"
        )
        low, high = (mid, high) if rms > RINGING_RAD else (low, mid)
    chosen = 2.0 * high
    print(f"threshold {high:.1f} 1/s; the twin takes twice it, {chosen:.0f} 1/s:")
    for name, inertia in zip(FINGERS, total_inertia(plant), strict=True):
        print(f"  {name:7s} finger_damping_n_m_s_rad = {chosen * inertia:.4g}")


if __name__ == "__main__":
    main()

"""What it would take for the paper's RBFNNO to show Table 3's errors on a stable twin.

Table 3 reports a stable mean error of 0.065-0.082 rad on the passive protocol. The paper
twin (no limit cycle, Table 2 reached) gives the paper's RBFNNO about a seventh of that.
This benchmark varies, one at a time, each repeatable effect the paper names or implies,
up to the largest size Table 2 and the paper's no-oscillation statement allow, with the
finger stiffness re-fitted to Table 2 each time (``pamcore.calibration.fit_table2_load``):

* elastomer hysteresis up to the whole torque Table 2 leaves at 180 kPa (finger stiffness 0);
* the valve dead band likewise, up to the whole of that torque;
* flex-sensor noise ×3;
* the finger damping halved (at the ringing threshold of ``calibrate_twin.py``);

and prints, per variant, the stable-window (last 10 cycles of 2000 s) mean error per finger
as a fraction of Table 3's, the error above 1 Hz (RMS) and the reversal ratio.

Run: ``.venv/bin/python benchmarks/twin_error_budget.py`` (about 1 minute).
"""

from __future__ import annotations

import numpy as np

from pamcore.calibration import fit_table2_load
from pamcore.metrics import high_passed_rms, reversal_error_ratio
from pamcore.parameters import CHAMBER_A_MAX_KPA, FINGERS, TABLE3_TRACKING_ERROR_RAD, table2_arrays
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import TrackingExperiment

TABLE3_MEAN = np.array([TABLE3_TRACKING_ERROR_RAD[f][1] for f in FINGERS])


def per_finger(plant: PlantConfig, field: str, values: np.ndarray) -> PlantConfig:
    fingers = tuple(
        f.model_copy(update={field: float(v)}) for f, v in zip(plant.fingers, values, strict=True)
    )
    return PlantConfig(plant.rig, fingers, plant.source)


def table2_surplus(plant: PlantConfig) -> np.ndarray:
    """The moment Table 2 leaves at 180 kPa beyond the PAM, hysteresis and dead band, N·m:
    what a stronger effect could take before the finger no longer reaches Table 2."""
    model = pam_model(plant)
    flex, _ = table2_arrays()
    band = 0.5 * plant.column("valve_deadband_kpa")
    moment = model.torque_a_n_m_per_kpa * (CHAMBER_A_MAX_KPA - band)
    return np.asarray(moment - model.restoring_torque(flex) - plant.column("hysteresis_torque_n_m"))


def report(name: str, plant: PlantConfig) -> None:
    run = TrackingExperiment("rbfnno", plant, "passive", 2000.0, 0.01).run()
    stable = run.t_s > run.t_s[-1] - 250.0
    err = (run.desired_rad - run.measured_rad)[stable]
    mean = np.abs(err).mean(axis=0)
    hf = high_passed_rms(err, 0.01)
    rev = reversal_error_ratio(run.t_s[stable], run.desired_rad[stable], run.measured_rad[stable])
    print(
        f"{name:38s} "
        + " ".join(f"{m / t:5.2f}" for m, t in zip(mean, TABLE3_MEAN, strict=True))
        + f" | hf max {hf.max():.3f} rad | reversal ratio {rev.min():.2f}-{rev.max():.2f}"
    )


def main() -> None:
    base = PlantConfig.paper_twin()
    print("stable mean error / Table 3's, per finger (" + ", ".join(FINGERS) + ")")
    report("paper twin", base)
    surplus = 0.999 * table2_surplus(base)
    hysteresis = base.column("hysteresis_torque_n_m") + surplus
    report(
        "hysteresis at Table 2's limit",
        fit_table2_load(per_finger(base, "hysteresis_torque_n_m", hysteresis)),
    )
    band = base.column("valve_deadband_kpa") + 2.0 * surplus / pam_model(base).torque_a_n_m_per_kpa
    print(
        "  (hysteresis N·m: "
        + ", ".join(f"{h:.4f}" for h in hysteresis)
        + "; dead band kPa: "
        + ", ".join(f"{b:.1f}" for b in band)
        + ")"
    )
    report(
        "valve dead band at Table 2's limit",
        fit_table2_load(per_finger(base, "valve_deadband_kpa", band)),
    )
    report(
        "sensor noise x3", per_finger(base, "sensor_noise_rad", 3 * base.column("sensor_noise_rad"))
    )
    report(
        "finger damping halved",
        per_finger(base, "finger_damping_n_m_s_rad", 0.5 * base.column("finger_damping_n_m_s_rad")),
    )


if __name__ == "__main__":
    main()

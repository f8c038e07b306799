"""Calibration of the model to the paper's static measurements.

* :func:`pamcore.model.calibrate_free_pam` fits the PAM's three factors to the
  free 120 mm PAM (Section 4.2, Section 5).
* :func:`calibrate_finger_load` fits the patient's passive finger stiffness so
  that the PAM worn on each finger reaches Table 2's range at full pressure.
* :func:`identify_hysteresis` estimates each finger's hysteresis torque from a
  quasi-static inflation sweep, given the model and the fitted finger load.

Both act on the static model. A quasi-static sweep ends on a branch of the
hysteresis loop, not on its backbone: inflating, the hysteresis torque opposes the
motion, and the valve's dead band leaves the chamber half a band below the
command. :func:`calibrate_finger_load` takes both into account when they are given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pamcore.model import FloatArray, PamModel
from pamcore.parameters import CHAMBER_A_MAX_KPA, CHAMBER_B_MAX_KPA, table2_arrays
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig


@dataclass(frozen=True)
class FingerLoadCalibration:
    """Passive finger stiffness, ``(5,)`` each, N·m/rad."""

    flexion_stiffness_n_m_rad: FloatArray
    extension_stiffness_n_m_rad: FloatArray


def calibrate_finger_load(
    model: PamModel,
    flexion_rad: FloatArray | None = None,
    extension_rad: FloatArray | None = None,
    pressure_a_kpa: float = CHAMBER_A_MAX_KPA,
    pressure_b_kpa: float = CHAMBER_B_MAX_KPA,
    hysteresis_n_m: FloatArray | float = 0.0,
    valve_deadband_kpa: FloatArray | float = 0.0,
) -> FingerLoadCalibration:
    """Finger stiffness that stops each worn PAM at the measured range.

    At θ = flexion with chamber A at its maximum, the PAM's surplus moment over
    its own restoring torque and the hysteresis torque (which opposes the
    inflation) is what the finger resists; likewise in extension. The chamber
    settles half the valve's dead band (kPa, full width) below the command.
    Defaults to Table 2's ranges.

    Raises:
        ValueError: if a PAM cannot reach the range even unloaded.
    """
    t2_flex, t2_ext = table2_arrays()
    flex = t2_flex if flexion_rad is None else np.asarray(flexion_rad, dtype=np.float64)
    ext = t2_ext if extension_rad is None else np.asarray(extension_rad, dtype=np.float64)
    band = 0.5 * np.asarray(valve_deadband_kpa, dtype=np.float64)
    hyst = np.asarray(hysteresis_n_m, dtype=np.float64)
    surplus_flex = (
        model.torque_a_n_m_per_kpa * (pressure_a_kpa - band) - model.restoring_torque(flex) - hyst
    )
    surplus_ext = (
        model.torque_b_n_m_per_kpa * (pressure_b_kpa - band) + model.restoring_torque(-ext) - hyst
    )
    if np.any(surplus_flex < 0) or np.any(surplus_ext < 0):
        raise ValueError("a PAM cannot reach the requested range even without a finger")
    return FingerLoadCalibration(surplus_flex / flex, surplus_ext / ext)


def identify_hysteresis(
    model: PamModel,
    flexion_stiffness_n_m_rad: FloatArray,
    pressure_a_kpa: FloatArray,
    rising_angle_rad: FloatArray,
    upper_fraction: float = 0.5,
) -> FloatArray:
    """Hysteresis torque per finger, N·m, from a slow inflation sweep.

    On the rising branch, once the hysteresis element has saturated, the
    pressure's moment exceeds what the static model needs for the angle by
    the hysteresis torque. Only the sweep's upper part (pressures at or above
    ``upper_fraction`` of its maximum) is used, where that holds; the median
    rejects outliers.

    Args:
        pressure_a_kpa: ``(m,)`` chamber-A pressures, rising.
        rising_angle_rad: ``(m, 5)`` settled angles at those pressures.
    """
    p = np.asarray(pressure_a_kpa, dtype=np.float64)
    theta = np.asarray(rising_angle_rad, dtype=np.float64)
    upper = p >= upper_fraction * p.max()
    drive = model.torque_a_n_m_per_kpa[None, :] * p[upper, None]
    needed = model.restoring_torque(theta[upper]) + flexion_stiffness_n_m_rad * theta[upper]
    return np.asarray(np.maximum(np.median(drive - needed, axis=0), 0.0), dtype=np.float64)


def fit_table2_load(plant: PlantConfig) -> PlantConfig:
    """``plant`` with each finger's passive stiffness fitted to Table 2 on the sweep's branch.

    The hysteresis torque and valve dead band are the plant's own, so a twin whose
    friction or valve is changed still reaches Table 2 quasi-statically.
    """
    load = calibrate_finger_load(
        pam_model(plant),
        hysteresis_n_m=plant.column("hysteresis_torque_n_m"),
        valve_deadband_kpa=plant.column("valve_deadband_kpa"),
    )
    fingers = tuple(
        f.model_copy(
            update={
                "finger_flexion_stiffness_n_m_rad": float(kf),
                "finger_extension_stiffness_n_m_rad": float(ke),
            }
        )
        for f, kf, ke in zip(
            plant.fingers,
            load.flexion_stiffness_n_m_rad,
            load.extension_stiffness_n_m_rad,
            strict=True,
        )
    )
    return PlantConfig(plant.rig, fingers, plant.source)

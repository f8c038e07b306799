"""Robustness on hands a controller was not tuned on: a seeded Monte-Carlo family of plants.

Each plant is the paper twin with its documented TOML fields varied per finger,
independently, log-uniformly (uniformly for ranges that include zero):

* the patient's finger stiffness (``finger_flexion_stiffness_n_m_rad`` and
  ``finger_extension_stiffness_n_m_rad``, one factor): ×0.5–×3;
* spasticity (``spastic_gain_n_m_s_rad``): ×0–×10;
* elastomer hysteresis (``hysteresis_torque_n_m``): ×0.5–×2;
* valve and chamber time constants (``valve_time_constant_s``, ``fill_time_constant_s``,
  ``vent_time_constant_s``, one factor): ×0.5–×2;
* flex-sensor noise (``sensor_noise_rad``): ×0–×3;
* finger length 62–95 mm (against 78.5 mm), through ``finger_inertia_kg_m2`` ∝ length³.

The finger's inertia scales with the cube of its length (mass with length, inertia with
mass times length squared).
Every controller runs the passive protocol on every plant and on the unvaried base
plant (the nominal), started as a session starts it: pamdash's controller first
identifies the hand (``hand_model="identify"``, :func:`pamcore.tracking.identified_hand`),
unless asked to start from its nominal model (``"nominal"``). A finger *rings* when its
stable-window error above 1 Hz exceeds 0.03 rad RMS or its chamber-A command above 1 Hz
exceeds 10 kPa RMS (the twin's no-limit-cycle criterion).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from pamcore.exceptions import ParameterError
from pamcore.metrics import high_passed_rms
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.plant_config import PlantConfig
from pamcore.tracking import HandModelChoice, TrackingExperiment

REFERENCE_FINGER_LENGTH_MM = 78.5
FINGER_LENGTH_MM = (62.0, 95.0)
RINGING_ERROR_RAD = 0.03
RINGING_COMMAND_KPA = 10.0
DURATION_S = 500.0
"""20 passive cycles: the last 10 are the stable window, as for the 2000 s run."""
STABLE_S = 250.0
DT_S = 0.01


def _log_uniform(rng: np.random.Generator, low: float, high: float) -> FloatArray:
    return np.asarray(np.exp(rng.uniform(math.log(low), math.log(high), N_FINGERS)))


def varied_plant(base: PlantConfig, rng: np.random.Generator) -> PlantConfig:
    """One member of the family: ``base`` with each finger's fields varied (module docstring)."""
    stiffness = _log_uniform(rng, 0.5, 3.0)
    spastic = rng.uniform(0.0, 10.0, N_FINGERS)
    hysteresis = _log_uniform(rng, 0.5, 2.0)
    pressure_lag = _log_uniform(rng, 0.5, 2.0)
    noise = rng.uniform(0.0, 3.0, N_FINGERS)
    length_mm = rng.uniform(*FINGER_LENGTH_MM, N_FINGERS)
    inertia = (length_mm / REFERENCE_FINGER_LENGTH_MM) ** 3
    fingers = tuple(
        f.model_copy(
            update={
                "finger_flexion_stiffness_n_m_rad": f.finger_flexion_stiffness_n_m_rad
                * stiffness[i],
                "finger_extension_stiffness_n_m_rad": f.finger_extension_stiffness_n_m_rad
                * stiffness[i],
                "spastic_gain_n_m_s_rad": f.spastic_gain_n_m_s_rad * spastic[i],
                "hysteresis_torque_n_m": f.hysteresis_torque_n_m * hysteresis[i],
                "valve_time_constant_s": f.valve_time_constant_s * pressure_lag[i],
                "fill_time_constant_s": f.fill_time_constant_s * pressure_lag[i],
                "vent_time_constant_s": f.vent_time_constant_s * pressure_lag[i],
                "sensor_noise_rad": f.sensor_noise_rad * noise[i],
                "finger_inertia_kg_m2": f.finger_inertia_kg_m2 * inertia[i],
            }
        )
        for i, f in enumerate(base.fingers)
    )
    return PlantConfig(base.rig, fingers, f"{base.source} (varied)")


@dataclass(frozen=True)
class PlantOutcome:
    """One plant's per-finger figures over the stable window, ``(5,)`` each."""

    rmse_rad: FloatArray
    rings: np.ndarray
    overshoot_rad: FloatArray


def run_on_plant(
    controller: str,
    plant: PlantConfig,
    seed: int,
    settings: Mapping[str, float] | None = None,
    hand_model: HandModelChoice = "identify",
) -> PlantOutcome:
    """The passive protocol on one plant: stable RMSE, ringing, overshoot past the prescription.

    The RMSE is the finger's (the twin's true angle against the desired), as the
    overshoot below; ringing is judged on what the rig sees (the measured angle's error
    and the command), as the supervisor would.

    Overshoot is how far the finger (the twin's true angle: the family's sensor noise goes
    up to three times the paper twin's, and noise is not motion) goes beyond the
    trajectory's peak or below its rest, over the whole run (0 if never).
    """
    run = TrackingExperiment(
        controller,
        plant,
        "passive",
        DURATION_S,
        DT_S,
        seed=seed,
        settings=settings or {},
        hand_model=hand_model,
    ).run()
    stable = run.t_s > run.t_s[-1] - STABLE_S
    err = (run.desired_rad - run.measured_rad)[stable]
    true_err = (run.desired_rad - run.true_angle_rad)[stable]
    rmse = np.sqrt(np.mean(true_err * true_err, axis=0))
    rings = (high_passed_rms(err, DT_S) > RINGING_ERROR_RAD) | (
        high_passed_rms(run.pressure_cmd_kpa[stable, :, 0], DT_S) > RINGING_COMMAND_KPA
    )
    above = run.true_angle_rad - run.desired_rad.max(axis=0)
    below = run.desired_rad.min(axis=0) - run.true_angle_rad
    overshoot = np.maximum(np.maximum(above, below).max(axis=0), 0.0)
    return PlantOutcome(np.asarray(rmse), np.asarray(rings), np.asarray(overshoot))


def robustness(
    controller: str,
    plants: int,
    seed: int = 0,
    base: PlantConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    settings: Mapping[str, float] | None = None,
    hand_model: HandModelChoice = "identify",
) -> dict[str, object]:
    """The family's figures per finger (the ``bench robustness --json`` format), the
    controller's ``settings`` overridden by name on every plant (``--set``), each run
    started from ``hand_model`` (module docstring).

    Raises:
        ParameterError: if ``plants`` < 1.
    """
    if isinstance(plants, bool) or plants < 1:
        raise ParameterError("plants", f"must be at least 1, got {plants}")
    rng = np.random.default_rng(seed)
    twin = base or PlantConfig.paper_twin()
    nominal = run_on_plant(controller, twin, seed, settings, hand_model)
    outcomes = []
    for k in range(plants):
        plant = varied_plant(twin, rng)
        outcomes.append(run_on_plant(controller, plant, seed + k, settings, hand_model))
        if progress is not None:
            progress(k + 1, plants)
    rmse = np.array([o.rmse_rad for o in outcomes])
    rings = np.array([o.rings for o in outcomes])
    overshoot = np.array([o.overshoot_rad for o in outcomes])
    return {
        "controller": controller,
        "plants": plants,
        "seed": seed,
        "settings": dict(settings or {}),
        "hand_model": hand_model,
        "duration_s": DURATION_S,
        "stable_window_s": STABLE_S,
        "fingers": {
            name: {
                "nominal_rmse_rad": float(nominal.rmse_rad[i]),
                "rmse_p50_rad": float(np.percentile(rmse[:, i], 50)),
                "rmse_p95_rad": float(np.percentile(rmse[:, i], 95)),
                "limit_cycle_fraction": float(rings[:, i].mean()),
                "max_overshoot_rad": float(overshoot[:, i].max()),
            }
            for i, name in enumerate(FINGERS)
        },
    }

"""Tracking experiments as the paper runs them: controller + twin + trajectory → statistics."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from pamcore.calibration import calibrate_finger_load, identify_hysteresis
from pamcore.controllers import Controller, ControllerSetup, make_controller
from pamcore.exceptions import ParameterError
from pamcore.hand_model import (
    HAND_MODEL_CONTROLLERS,
    TARGET_FRACTION,
    HandModel,
    fit_hand_model,
    startup_schedule,
    with_hand_model,
)
from pamcore.metrics import WINDOW_S, FingerStatistics
from pamcore.model import FloatArray
from pamcore.plant import DigitalTwin, pam_model
from pamcore.plant_config import PlantConfig
from pamcore.simulation import TrackingRun, simulate
from pamcore.sweep import hold_reading
from pamcore.trajectories import PaperSine, PassiveTrajectory, Trajectory

TRAJECTORIES = ("paper-sine", "passive")

SAMPLE_HORIZON_S = 50.0
"""How much of the desired trajectory the RBF centres are clustered on, s."""


def trajectory_named(name: str) -> Trajectory:
    """``paper-sine`` (Section 4.3) or ``passive`` (Section 4.4's defaults)."""
    if name == "paper-sine":
        return PaperSine()
    if name == "passive":
        return PassiveTrajectory()
    raise ParameterError("trajectory", f"unknown {name!r}; allowed: {', '.join(TRAJECTORIES)}")


STABLE_CYCLES = 10
"""Cycles of a passive protocol that make its stable window (Table 3, as the twin issue
reads "when the angle signal is tracked stably")."""


def stable_window_s(trajectory: Trajectory) -> float:
    """The stable window, s: a passive protocol's last :data:`STABLE_CYCLES` cycles, else
    the last 20 s (Section 4.3). A shorter run's stable window is the whole run."""
    if isinstance(trajectory, PassiveTrajectory):
        return STABLE_CYCLES * trajectory.period_s
    return WINDOW_S


def desired_samples(
    trajectory: Trajectory, dt_s: float, horizon_s: float = SAMPLE_HORIZON_S
) -> FloatArray:
    """Samples ``(n, 5, 2)`` of (θd, θ̇d) over the first ``horizon_s``, for the RBF centres."""
    t = np.arange(0.0, horizon_s, max(dt_s, 0.01))
    pos, vel, _ = trajectory.evaluate(t)
    return np.stack([pos, vel], axis=2)


SWEEP_PRESSURES_KPA = np.linspace(0.0, 180.0, 10)
SWEEP_HOLD_S = 3.0


def inflation_sweep(
    plant: PlantConfig,
    pressures_kpa: FloatArray = SWEEP_PRESSURES_KPA,
    hold_s: float = SWEEP_HOLD_S,
    seed: int = 0,
) -> FloatArray:
    """Settled measured angles ``(m, 5)`` after holding each chamber-A pressure in turn.

    The slow sweep a clinic runs on a patient's glove to identify hysteresis;
    each reading is the mean of the sensor over the hold's last second.
    """
    twin = DigitalTwin(plant, seed)
    return np.array([hold_reading(twin, p, 0.0, hold_s) for p in pressures_kpa])


def identified_hysteresis(plant: PlantConfig, seed: int = 0) -> FloatArray:
    """Each finger's hysteresis torque as the sweep identifies it, N·m."""
    model = pam_model(plant)
    load = calibrate_finger_load(model)
    return identify_hysteresis(
        model,
        load.flexion_stiffness_n_m_rad,
        SWEEP_PRESSURES_KPA,
        inflation_sweep(plant, seed=seed),
    )


def identified_hand(
    plant: PlantConfig, setup: ControllerSetup, peak_rad: FloatArray, dt_s: float, seed: int = 0
) -> HandModel:
    """The start-up identification a session runs before tracking (``pamcore.hand_model``),
    on a twin of ``plant``: its protocol to half of ``peak_rad`` ``(5,)``, open loop (its
    small commands are what the supervisor passes unchanged), and the fit."""
    bias = setup.limits.bias_kpa
    schedule = startup_schedule(
        setup.model, TARGET_FRACTION * np.asarray(peak_rad), dt_s, bias, setup.hysteresis_n_m
    )
    twin = DigitalTwin(plant, seed)
    measured = np.empty_like(schedule.command_a_kpa)
    for k in range(schedule.t_s.shape[0]):
        twin.step(schedule.command_a_kpa[k], schedule.command_b_kpa[k], dt_s)
        measured[k], _ = twin.measure()
    return fit_hand_model(
        setup.model, schedule, measured, schedule.command_a_kpa, schedule.command_b_kpa, bias
    )


HandModelChoice = Literal["nominal", "identify"]


@dataclass(frozen=True)
class TrackingExperiment:
    """One run's inputs; :meth:`run` gives the run.

    ``settings`` overrides some of the controller's documented settings by name
    (``--set NAME=VALUE``; :func:`pamcore.controllers.controller_settings`).
    ``hand_model="identify"`` runs a session's start-up identification on the plant
    first (:func:`identified_hand`, to the trajectory's peak) for the controllers whose
    feed-forward uses one (pamdash's), as a session does by default; ``"nominal"`` (the
    default here) starts from the nominal model, as ``bench tracking`` does.
    """

    controller: str
    plant: PlantConfig
    trajectory: str = "paper-sine"
    duration_s: float = 2000.0
    dt_s: float = 0.01
    nodes: int = 10
    seed: int = 0
    settings: Mapping[str, float] = field(default_factory=dict)
    hand_model: HandModelChoice = "nominal"

    def build(self) -> tuple[Controller, Trajectory]:
        """The controller, set up as the bench sets it up, and the trajectory."""
        traj = trajectory_named(self.trajectory)
        setup = ControllerSetup(
            model=pam_model(self.plant),
            desired_samples=desired_samples(traj, self.dt_s),
            nodes=self.nodes,
            seed=self.seed,
            hysteresis_n_m=identified_hysteresis(self.plant, self.seed),
        )
        bounds = traj.bounds()
        if self.hand_model == "identify" and self.controller in HAND_MODEL_CONTROLLERS:
            if bounds is None:
                raise ParameterError("hand_model", f"{self.trajectory} has no peak to identify to")
            hand = identified_hand(self.plant, setup, bounds[0], self.dt_s, self.seed)
            setup = with_hand_model(setup, hand)
        return make_controller(self.controller, setup, self.settings), traj

    def run(self) -> TrackingRun:
        controller, traj = self.build()
        return simulate(controller, self.plant, traj, self.duration_s, self.dt_s, self.seed)


def statistics_dict(stats: dict[str, FingerStatistics]) -> dict[str, dict[str, object]]:
    """Statistics per finger as plain dicts (the ``--json`` format)."""
    return {name: s.as_dict() for name, s in stats.items()}

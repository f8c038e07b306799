"""Closed-loop simulation of a controller on the digital twin, in one compiled loop.

Each period: the twin's sensors are read, the velocity is estimated from the
measured angle (a first-order filtered difference, as the rig must), the
controller computes the chamber commands, and the twin advances by the period
plus the rig's timing jitter. The kernels are the same ones
:class:`~pamcore.plant.DigitalTwin` and :class:`~pamcore.controllers.base.Controller`
call step by step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from pamcore.controllers.base import Controller, Kernel, finite_inputs, split_command
from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.metrics import (
    WINDOW_S,
    FingerStatistics,
    OscillationStatistics,
    last_window,
    oscillation_samples_needed,
    oscillation_statistics,
    tracking_statistics,
)
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.plant import N_STATE, THETA, pack_parameters, plant_measure, plant_step
from pamcore.plant_config import PlantConfig
from pamcore.trajectories import Trajectory

VELOCITY_FILTER_S = 0.02
"""Time constant of the velocity estimate's low-pass filter, s."""

MAX_STEPS = 50_000_000


@njit(cache=True)
def estimate_velocity(
    angle: FloatArray, previous: FloatArray, velocity: FloatArray, dt: float, tau: float
) -> None:
    """Filtered difference of the measured angle, in place: ``velocity`` and ``previous``."""
    a = dt / (tau + dt)
    for i in range(angle.shape[0]):
        raw = (angle[i] - previous[i]) / dt
        velocity[i] += a * (raw - velocity[i])
        previous[i] = angle[i]


@njit(cache=False)  # takes a kernel as argument: numba cannot cache it
def _closed_loop(
    kernel: Kernel,
    c_params: FloatArray,
    c_state: FloatArray,
    split: FloatArray,
    p_params: FloatArray,
    p_state: FloatArray,
    yd: FloatArray,
    yd_dot: FloatArray,
    yd_ddot: FloatArray,
    sensor_noise: FloatArray,
    ripple_noise: FloatArray,
    jitter: FloatArray,
    dt: float,
    substeps: int,
    vel_tau: float,
    true_angle: FloatArray,
    measured: FloatArray,
    pressure_cmd: FloatArray,
    pressure: FloatArray,
) -> None:
    n = yd.shape[0]
    nf = yd.shape[1]
    angle = np.zeros(nf)
    previous = np.zeros(nf)
    velocity = np.zeros(nf)
    meas_p = np.zeros((nf, 2))
    valid = np.zeros(nf, dtype=np.bool_)
    command = np.zeros((nf, 2))
    pa = np.zeros(nf)
    pb = np.zeros(nf)
    for k in range(n):
        plant_measure(p_params, p_state, sensor_noise[k], angle, meas_p)
        if k == 0:
            previous[:] = angle
        estimate_velocity(angle, previous, velocity, dt, vel_tau)
        finite_inputs(angle, velocity, yd[k], yd_dot[k], yd_ddot[k], valid)
        kernel(c_params, c_state, valid, angle, velocity, yd[k], yd_dot[k], yd_ddot[k], dt, command)
        split_command(split, valid, command, pa, pb)
        for i in range(nf):
            true_angle[k, i] = p_state[i, THETA]
            measured[k, i] = angle[i]
            pressure_cmd[k, i, 0] = pa[i]
            pressure_cmd[k, i, 1] = pb[i]
            pressure[k, i, 0] = meas_p[i, 0]
            pressure[k, i, 1] = meas_p[i, 1]
        plant_step(p_params, p_state, pa, pb, ripple_noise[k], dt + jitter[k], substeps)


@dataclass(frozen=True)
class TrackingRun:
    """A finished closed-loop run: time series ``(n, 5)`` and statistics."""

    t_s: FloatArray
    desired_rad: FloatArray
    true_angle_rad: FloatArray
    measured_rad: FloatArray
    pressure_cmd_kpa: FloatArray
    pressure_kpa: FloatArray
    wall_s: float
    """Wall time of the closed loop itself, compilation excluded, s."""

    def statistics(
        self, window_s: float = WINDOW_S, stable_window_s: float | None = None
    ) -> dict[str, FingerStatistics]:
        """Per-finger error statistics of the measured angle (what the rig sees): whole run,
        first ``window_s``, last ``stable_window_s`` (``window_s`` unless given)."""
        return tracking_statistics(
            self.t_s, self.desired_rad, self.measured_rad, window_s, stable_window_s
        )

    def oscillation(
        self, stable_window_s: float = WINDOW_S
    ) -> dict[str, OscillationStatistics] | None:
        """Per-finger limit-cycle measure (:func:`~pamcore.metrics.oscillation_statistics`)
        over the last ``stable_window_s``; ``None`` if that holds fewer than
        :data:`~pamcore.metrics.MIN_CUTOFF_PERIODS` periods of the cut-off."""
        last = last_window(self.t_s, stable_window_s)
        dt = float(self.t_s[1] - self.t_s[0]) if len(self.t_s) > 1 else 0.0
        if dt <= 0.0 or int(np.sum(last)) < oscillation_samples_needed(dt):
            return None
        stats = oscillation_statistics(
            dt,
            self.desired_rad[last] - self.measured_rad[last],
            self.pressure_cmd_kpa[last, :, 0],
        )
        return dict(zip(FINGERS, stats, strict=True))


def draw_noise(n: int, seed: int, timing_jitter_s: float, dt_s: float) -> tuple[FloatArray, ...]:
    """All the run's randomness, drawn up front from one seeded generator."""
    rng = np.random.default_rng(seed)
    sensor = rng.standard_normal((n, N_FINGERS))
    ripple = rng.standard_normal((n, N_FINGERS, 2))
    # Clipped at ±3σ and to half a period so a period never shrinks to nothing.
    lim = min(3.0 * timing_jitter_s, 0.5 * dt_s)
    jitter = np.clip(timing_jitter_s * rng.standard_normal(n), -lim, lim)
    return sensor, ripple, jitter


def simulate(
    controller: Controller,
    plant: PlantConfig,
    trajectory: Trajectory,
    duration_s: float,
    dt_s: float,
    seed: int = 0,
) -> TrackingRun:
    """Run ``controller`` on the twin of ``plant`` along ``trajectory``.

    The controller and a fresh twin start at rest; the same seed gives the same
    run, bit for bit.
    """
    require_finite_in_range("duration_s", duration_s, 0.0, 1e7, low_inclusive=False)
    require_finite_in_range("dt_s", dt_s, 0.0, 1.0, low_inclusive=False)
    n = math.floor(duration_s / dt_s + 1e-9)
    if n < 1:
        raise ParameterError("duration_s", f"must be at least one period (dt_s = {dt_s:g})")
    if n > MAX_STEPS:
        raise ParameterError("duration_s", f"must be at most {MAX_STEPS} periods of dt_s")
    t = np.arange(n, dtype=np.float64) * dt_s
    yd, yd_dot, yd_ddot = (np.ascontiguousarray(a) for a in trajectory.evaluate(t))
    sensor, ripple, jitter = draw_noise(n, seed, plant.rig.timing_jitter_s, dt_s)
    p_params = pack_parameters(plant)
    p_state = np.zeros((N_FINGERS, N_STATE))
    controller.reset()
    true_angle = np.empty((n, N_FINGERS))
    measured = np.empty((n, N_FINGERS))
    pressure_cmd = np.empty((n, N_FINGERS, 2))
    pressure = np.empty((n, N_FINGERS, 2))

    def invoke(c_state: FloatArray, state: FloatArray, rows: slice) -> None:
        _closed_loop(
            controller.kernel,
            controller.params,
            c_state,
            controller.split,
            p_params,
            state,
            yd[rows],
            yd_dot[rows],
            yd_ddot[rows],
            sensor[rows],
            ripple[rows],
            jitter[rows],
            dt_s,
            plant.rig.substeps,
            VELOCITY_FILTER_S,
            true_angle[rows],
            measured[rows],
            pressure_cmd[rows],
            pressure[rows],
        )

    # One period on copies first, so the timing below excludes compilation; the
    # real run then overwrites the row it wrote.
    invoke(controller.state.copy(), p_state.copy(), slice(0, 1))
    start = time.perf_counter()
    invoke(controller.state, p_state, slice(None))
    wall = time.perf_counter() - start
    return TrackingRun(t, yd, true_angle, measured, pressure_cmd, pressure, wall)

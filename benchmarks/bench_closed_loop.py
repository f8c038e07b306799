"""Closed-loop simulation speed: the compiled loop against a general-purpose integrator.

Five fingers, the paper's RBFNNO with 10 nodes, the paper-sine trajectory at
dt = 0.01 s on the paper twin:

1. the compiled loop (``pamcore.simulation.simulate``) for the paper's 2000 s,
   timed after a warm-up run that compiles it;
2. the same closed loop with the plant integrated by ``scipy.integrate.solve_ivp``
   (RK45) between control periods, the controller stepped from Python, for a
   shorter span (``--ivp-duration``), and the compiled loop over the same span:
   the ratio of the two wall times.

Run: ``.venv/bin/python benchmarks/bench_closed_loop.py``. Figures go into
``docs/performance.md`` by hand, with the machine and date.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.integrate import solve_ivp

from pamcore.controllers import Controller, ControllerSetup, make_controller
from pamcore.parameters import N_FINGERS
from pamcore.plant import (
    N_CONTINUOUS,
    N_STATE,
    pack_parameters,
    pam_model,
    plant_derivative,
    plant_measure,
    update_ripple,
    update_setpoints,
)
from pamcore.plant_config import PlantConfig
from pamcore.simulation import VELOCITY_FILTER_S, draw_noise, estimate_velocity
from pamcore.tracking import TrackingExperiment, desired_samples, trajectory_named


def compiled_wall(plant: PlantConfig, duration_s: float, dt_s: float) -> float:
    return TrackingExperiment("rbfnno", plant, "paper-sine", duration_s, dt_s).run().wall_s


def ivp_wall(controller: Controller, plant: PlantConfig, duration_s: float, dt_s: float) -> float:
    """The same loop, plant by solve_ivp(RK45) between periods, controller from Python."""
    traj = trajectory_named("paper-sine")
    n = round(duration_s / dt_s)
    t = np.arange(n, dtype=np.float64) * dt_s
    yd, yd_dot, yd_ddot = traj.evaluate(t)
    sensor, ripple, jitter = draw_noise(n, 0, plant.rig.timing_jitter_s, dt_s)
    params = pack_parameters(plant)
    state = np.zeros((N_FINGERS, N_STATE))
    angle = np.zeros(N_FINGERS)
    pressure = np.zeros((N_FINGERS, 2))
    previous = np.zeros(N_FINGERS)
    velocity = np.zeros(N_FINGERS)
    deriv = np.zeros((N_FINGERS, N_CONTINUOUS))

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        state[:, :N_CONTINUOUS] = y.reshape(N_FINGERS, N_CONTINUOUS)
        plant_derivative(params, state, deriv)
        return deriv.ravel().copy()

    controller.reset()
    start = time.perf_counter()
    for k in range(n):
        plant_measure(params, state, sensor[k], angle, pressure)
        if k == 0:
            previous[:] = angle
        estimate_velocity(angle, previous, velocity, dt_s, VELOCITY_FILTER_S)
        pa, pb = controller.step(angle, velocity, yd[k], yd_dot[k], yd_ddot[k], dt_s)
        step = dt_s + jitter[k]
        update_ripple(params, state, ripple[k], step)
        update_setpoints(params, state, pa, pb)

        sol = solve_ivp(
            rhs,
            (0.0, step),
            state[:, :N_CONTINUOUS].ravel().copy(),
            method="RK45",
            rtol=1e-6,
            atol=1e-9,
        )
        state[:, :N_CONTINUOUS] = sol.y[:, -1].reshape(N_FINGERS, N_CONTINUOUS)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2000.0)
    parser.add_argument("--ivp-duration", type=float, default=50.0)
    parser.add_argument("--dt", type=float, default=0.01)
    args = parser.parse_args()
    plant = PlantConfig.paper_twin()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    start = time.perf_counter()
    compiled_wall(plant, 1.0, args.dt)
    print(f"compile (first run, 1 s simulated): {time.perf_counter() - start:.2f} s")
    wall = compiled_wall(plant, args.duration, args.dt)
    print(
        f"compiled loop: {args.duration:g} s simulated in {wall:.3f} s wall "
        f"= {args.duration / wall:,.0f}x real time"
    )
    short = compiled_wall(plant, args.ivp_duration, args.dt)
    setup = ControllerSetup(
        pam_model(plant), desired_samples(trajectory_named("paper-sine"), args.dt)
    )
    ivp = ivp_wall(make_controller("rbfnno", setup), plant, args.ivp_duration, args.dt)
    print(
        f"solve_ivp loop: {args.ivp_duration:g} s simulated in {ivp:.2f} s wall "
        f"= {args.ivp_duration / ivp:,.1f}x real time"
    )
    print(
        f"compiled loop over the same {args.ivp_duration:g} s: {short:.4f} s wall; "
        f"ratio solve_ivp / compiled = {ivp / short:,.0f}"
    )


if __name__ == "__main__":
    main()

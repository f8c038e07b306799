"""A bench run through the safety supervisor: a session's loop, on a virtual clock.

``pamdash bench tracking --supervised`` steps the objects a session's loop process builds
(:mod:`hardware.process`): the simulated glove over the twin, the safety supervisor between
the controller and the valves, and the control loop, here on a
:class:`~hardware.clock.VirtualClock` so that it runs as fast as the CPU goes, not in real
time. The hardware tests build the same rig (:func:`virtual_rig`).

What differs from the compiled bench (:func:`pamcore.simulation.simulate`): the glove steps
the twin by the clock's time since the last read, in steps of at most 5 ms, with no timing
jitter; every alarm of ``docs/safety.md`` is live (a latch vents the glove for the rest of
the run, as in a session until a person resets); and the supervisor's limits (range of
motion, prescription, caps, rise rate) shape what reaches the valves.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from hardware.active import ActiveSpec, ActiveTrajectory
from hardware.broadcast import Subscription
from hardware.clock import VirtualClock
from hardware.config import FaultSpec, SimulatedGloveConfig
from hardware.drivers.simulated import SimulatedGlove
from hardware.emg import LslEmgSource
from hardware.loop import ControlLoop, LoopSample
from hardware.safety import SafetyEvent, SafetyLimits, SafetySupervisor
from pamcore.controllers import Controller, make_controller
from pamcore.exceptions import ParameterError
from pamcore.parameters import N_FINGERS, table2_arrays
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.simulation import MAX_STEPS, TrackingRun
from pamcore.tracking import TrackingExperiment
from pamcore.trajectories import Trajectory


@dataclass
class VirtualRig:
    """A session's loop on a virtual clock: glove, supervisor, loop."""

    clock: VirtualClock
    glove: SimulatedGlove
    supervisor: SafetySupervisor
    loop: ControlLoop


def virtual_rig(
    controller: Controller,
    trajectory: Trajectory,
    limits: SafetyLimits | None = None,
    period_s: float = 0.01,
    glove: SimulatedGlove | None = None,
    plant: PlantConfig | None = None,
    seed: int = 0,
    faults: list[FaultSpec] | None = None,
) -> VirtualRig:
    """Connect a simulated glove (``glove``, or one over ``plant`` with ``seed`` and
    ``faults``) on a virtual clock and build the supervised loop around it, as a session's
    loop process does (``hardware.process``)."""
    if glove is None:
        config = SimulatedGloveConfig(seed=seed, faults=faults or [])
        glove = SimulatedGlove(config, VirtualClock(), plant)
    clock = glove.clock
    if not isinstance(clock, VirtualClock):
        raise ParameterError("glove", "a virtual rig's glove must run on a VirtualClock")
    glove.connect()
    supervisor = SafetySupervisor(glove, limits, clock, period_s)
    loop = ControlLoop(glove, controller, trajectory, supervisor, period_s, clock)
    return VirtualRig(clock, glove, supervisor, loop)


def run_collecting(loop: ControlLoop, seconds: float) -> list[LoopSample]:
    """Run ``loop`` in this thread for ``seconds`` of its time; every sample it made."""
    sub = loop.samples.subscribe(10_000_000)
    loop.run(seconds)
    loop.samples.unsubscribe(sub)
    return sub.drain()


@dataclass
class ActiveRig:
    """An active session's loop on a virtual clock (:func:`active_virtual_rig`)."""

    glove: SimulatedGlove
    supervisor: SafetySupervisor
    loop: ControlLoop
    trajectory: ActiveTrajectory
    limits: SafetyLimits

    def run(self, seconds: float) -> list[LoopSample]:
        return run_collecting(self.loop, seconds)


def active_virtual_rig(
    glove: SimulatedGlove,
    spec: ActiveSpec,
    emg: LslEmgSource | None = None,
    controller: str = "pamdash",
) -> ActiveRig:
    """The loop an active session's process builds (``backend.sessions.active``), around
    ``glove`` (connected here; on a :class:`~hardware.clock.VirtualClock` it runs as fast
    as the CPU goes), with Table 2's range and the paper twin's model for the controller."""
    clock = glove.clock
    glove.connect()
    flexion, extension = table2_arrays()
    limits = SafetyLimits(flexion_limit_rad=flexion, extension_limit_rad=extension)
    supervisor = SafetySupervisor(glove, limits, clock, 0.01)
    trajectory = ActiveTrajectory(spec, clock, emg, notify=supervisor.notify)
    setup, _ = spec.controller_setup(pam_model(PlantConfig.paper_twin()), flexion, extension)
    loop = ControlLoop(
        glove, make_controller(controller, setup), trajectory, supervisor, 0.01, clock
    )
    trajectory.pause = loop.pause
    return ActiveRig(glove, supervisor, loop, trajectory, limits)


class _Recorder(Subscription[LoopSample]):
    """Every period's sample written into arrays as it is published (a run's whole length
    as sample objects would take hundreds of MB), with the twin's true angle."""

    def __init__(self, n: int, glove: SimulatedGlove) -> None:
        super().__init__(1)
        self.glove = glove
        self.count = 0
        self.t_s = np.zeros(n)
        self.desired = np.zeros((n, N_FINGERS))
        self.true_angle = np.zeros((n, N_FINGERS))
        self.measured = np.zeros((n, N_FINGERS))
        self.command = np.zeros((n, N_FINGERS, 2))
        self.pressure = np.zeros((n, N_FINGERS, 2))

    def put(self, item: LoopSample) -> None:
        k = self.count
        if k >= self.t_s.shape[0]:
            return
        self.t_s[k] = item.t_s
        self.desired[k] = item.desired_rad
        self.true_angle[k] = self.glove.twin.true_angle_rad
        self.measured[k] = item.measured_rad
        self.command[k, :, 0] = item.command_a_kpa
        self.command[k, :, 1] = item.command_b_kpa
        self.pressure[k] = item.pressure_kpa
        self.count = k + 1


@dataclass(frozen=True)
class SupervisedRun:
    """A bench run through the supervisor: the time series, and every safety event with
    its time since the run's start, s."""

    run: TrackingRun
    alarms: tuple[tuple[float, SafetyEvent], ...]

    def alarms_dict(self) -> list[dict[str, object]]:
        """The ``alarms`` of ``bench tracking --supervised --json``."""
        return [
            {
                "t_s": round(t, 6),
                "alarm": e.alarm.value,
                "finger": e.finger,
                "message": e.message,
                "priority": e.priority.value,
                "latched": e.latched,
            }
            for t, e in self.alarms
        ]


def run_supervised(
    experiment: TrackingExperiment, limits: SafetyLimits | None = None
) -> SupervisedRun:
    """``experiment`` stepped through the safety supervisor on the simulated glove.

    The controller is set up as the compiled bench sets it up
    (:meth:`~pamcore.tracking.TrackingExperiment.build`); the supervisor's limits are
    ``limits`` (the defaults: Table 2's range, the paper's caps). ``wall_s`` is the loop's
    own time, set-up and compilation excluded.
    """
    dt = experiment.dt_s
    n = math.floor(experiment.duration_s / dt + 1e-9)
    if not 1 <= n <= MAX_STEPS:
        raise ParameterError("duration_s", f"must be 1 to {MAX_STEPS} periods of dt_s")
    controller, trajectory = experiment.build()
    rig = virtual_rig(
        controller, trajectory, limits, dt, plant=experiment.plant, seed=experiment.seed
    )
    recorder = _Recorder(n, rig.glove)
    rig.loop.samples.attach(recorder)
    rig.loop.warm_up()
    t0 = rig.clock.now()
    start = time.perf_counter()
    rig.loop.run(n * dt)
    wall = time.perf_counter() - start
    rig.supervisor.vent()
    rig.glove.disconnect()
    m = recorder.count
    run = TrackingRun(
        recorder.t_s[:m],
        recorder.desired[:m],
        recorder.true_angle[:m],
        recorder.measured[:m],
        recorder.command[:m],
        recorder.pressure[:m],
        wall,
    )
    alarms = tuple((e.timestamp_s - t0, e) for e in rig.supervisor.history)
    return SupervisedRun(run, alarms)

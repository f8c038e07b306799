"""Shared set-up for the hardware tests: a simulated glove on a virtual clock."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hardware.clock import VirtualClock
from hardware.config import FaultSpec, SimulatedGloveConfig
from hardware.driver import SupervisedCommand
from hardware.drivers.simulated import SimulatedGlove
from hardware.loop import ControlLoop, LoopSample
from hardware.safety import SafetyLimits, SafetySupervisor
from hardware.supervised import run_collecting, virtual_rig
from pamcore.controllers import ControllerSetup, make_controller
from pamcore.parameters import N_FINGERS
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory, Trajectory


class RecordingGlove(SimulatedGlove):
    """The simulated glove, keeping every command that reached it."""

    def __init__(self, config: SimulatedGloveConfig, clock: VirtualClock) -> None:
        super().__init__(config, clock)
        self.sent: list[SupervisedCommand] = []
        self.vents = 0

    def send(self, command: SupervisedCommand) -> None:
        self.sent.append(command)
        super().send(command)

    def vent(self) -> None:
        self.vents += 1
        super().vent()


@dataclass
class Rig:
    clock: VirtualClock
    glove: RecordingGlove
    supervisor: SafetySupervisor
    loop: ControlLoop

    def run(self, seconds: float) -> list[LoopSample]:
        return run_collecting(self.loop, seconds)


def make_rig(
    faults: list[FaultSpec] | None = None,
    limits: SafetyLimits | None = None,
    controller: str = "pid",
    trajectory: Trajectory | None = None,
    period_s: float = 0.01,
) -> Rig:
    glove = RecordingGlove(SimulatedGloveConfig(faults=faults or []), VirtualClock())
    traj = trajectory or PassiveTrajectory(period_s=10.0)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, period_s))
    rig = virtual_rig(make_controller(controller, setup), traj, limits, period_s, glove)
    return Rig(rig.clock, glove, rig.supervisor, rig.loop)


def supervised_command(a_kpa: ArrayLike, b_kpa: ArrayLike = 0.0) -> SupervisedCommand:
    """The command a safety supervisor (default limits) sends a glove for chamber pressures
    ``a_kpa`` and ``b_kpa`` (``(5,)`` or one for all), kPa: asked twice, a second apart on a
    virtual clock, so that its rise limit lets the second through whole. Only the
    supervisor makes commands (``hardware/driver.py``); driver tests take theirs from it."""
    clock = VirtualClock()
    supervisor = SafetySupervisor(RecordingGlove(SimulatedGloveConfig(), clock), clock=clock)
    supervisor.driver.connect()
    a = np.broadcast_to(np.asarray(a_kpa, dtype=np.float64), (N_FINGERS,))
    b = np.broadcast_to(np.asarray(b_kpa, dtype=np.float64), (N_FINGERS,))
    angles = np.zeros(N_FINGERS)
    supervisor.command(a, b, angles)
    clock.advance(1.0)
    command = supervisor.command(a, b, angles)
    supervisor.driver.disconnect()
    assert command is not None, "the supervisor vented instead"
    return command


def vented(glove: SimulatedGlove) -> bool:
    a, b = glove.commanded_kpa
    return bool(np.all(a == 0.0) and np.all(b == 0.0))

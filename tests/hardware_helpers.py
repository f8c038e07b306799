"""Shared set-up for the hardware tests: a simulated glove on a virtual clock."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hardware.clock import VirtualClock
from hardware.config import FaultSpec, SimulatedGloveConfig
from hardware.driver import SupervisedCommand
from hardware.drivers.simulated import SimulatedGlove
from hardware.loop import ControlLoop, LoopSample
from hardware.safety import SafetyLimits, SafetySupervisor
from hardware.supervised import virtual_rig
from pamcore.controllers import ControllerSetup, make_controller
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


def run_collecting(loop: ControlLoop, seconds: float) -> list[LoopSample]:
    """Run ``loop`` in this thread for ``seconds`` of its time; every sample it made."""
    sub = loop.samples.subscribe(10_000_000)
    loop.run(seconds)
    loop.samples.unsubscribe(sub)
    return sub.drain()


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


def vented(glove: SimulatedGlove) -> bool:
    a, b = glove.commanded_kpa
    return bool(np.all(a == 0.0) and np.all(b == 0.0))

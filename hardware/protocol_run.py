"""Measurement protocols on a glove: each period the protocol says what to command.

A :class:`Protocol` is a measurement the glove makes instead of tracking a trajectory
with a controller: the identification protocol's open-loop pressures
(``hardware.identification``), an assessment's steps (``hardware.assessment``). Each
period it is handed the sensor frame and returns the chamber pressures to ask for (and
what the patient is asked to do, and the angle it aims at, if any); it returns ``None``
when it is done. :class:`ProtocolRun` runs it as the control loop runs a controller,
with the same deadlines, pauses, stops and samples (:class:`~hardware.loop.PeriodicLoop`),
every command through the safety supervisor:

* paused or faulted, the protocol stands still (vented; its clock does not advance) and
  goes on from there once resumed;
* a latched fault ends the run at once with ``stop_on_fault`` (a run from the command
  line, where nobody can reset it).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hardware.clock import Clock
from hardware.driver import GloveDriver, SensorFrame
from hardware.errors import HardwareError
from hardware.loop import Instruction, LoopSample, PeriodicLoop
from hardware.safety import SafetySupervisor
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

NO_ANGLE = np.full(N_FINGERS, math.nan)
RELAX = np.zeros(N_FINGERS)


@dataclass(frozen=True)
class ProtocolStep:
    """What a protocol asks for in one period.

    Attributes:
        command_a_kpa, command_b_kpa: chamber pressures ``(5,)``, kPa (the supervisor
            caps, rate-limits and holds them).
        desired_rad: the angle it aims at ``(5,)``, rad, NaN where none (open loop).
        intent: what the patient is asked to do ``(5,)`` in [-1, 1]
            (:meth:`~hardware.driver.GloveDriver.instruct`), or ``None`` for no change.
        instruction: the same for the patient's screen (the sample carries it to the
            live console), or ``None`` for none.
    """

    command_a_kpa: FloatArray
    command_b_kpa: FloatArray
    desired_rad: FloatArray = field(default_factory=lambda: NO_ANGLE)
    intent: FloatArray | None = None
    instruction: Instruction | None = None


class Protocol(ABC):
    """A measurement, period by period (see the module docstring)."""

    name: str = "protocol"
    """What it is, in a sentence's words ("identification protocol")."""
    duration_s: float
    """Its planned length, s (for the progress shown; the protocol decides when it ends)."""

    def attach(self, supervisor: SafetySupervisor) -> None:  # noqa: B027 - most need nothing
        """The supervisor it runs under, before the first step (to see what it does: a
        finger it yields on, say)."""

    def warm_up(self) -> None:  # noqa: B027 - most protocols have nothing to compile
        """Compile what the first period would (a controller's kernels), commanding nothing."""

    @abstractmethod
    def step(self, k: int, frame: SensorFrame) -> ProtocolStep | None:
        """Period ``k`` of the protocol (pauses not counted), given this period's frame
        (checked by the supervisor); ``None`` when done."""

    def result(self) -> Any:
        """What it measured, once done (plain data that pickles); ``None`` if nothing."""
        return None


class ProtocolStoppedError(RuntimeError):
    """The supervisor latched a fault, or the glove stopped answering, during a protocol
    run that stops on faults: the run ends there. ``recording``: what was recorded until
    then, if anything (``pamcore.identification.Recording`` for the identification)."""

    def __init__(self, message: str, recording: Any = None) -> None:
        super().__init__(message)
        self.recording = recording


class ProtocolRun(PeriodicLoop):
    """A :class:`Protocol` on a glove, through the supervisor, one step per period."""

    def __init__(
        self,
        driver: GloveDriver,
        protocol: Protocol,
        supervisor: SafetySupervisor,
        period_s: float = 0.01,
        clock: Clock | None = None,
        stop_on_fault: bool = False,
    ) -> None:
        super().__init__(driver, supervisor, period_s, clock)
        self.protocol = protocol
        protocol.attach(supervisor)
        self.stop_on_fault = stop_on_fault
        self.stopped_by: str | None = None
        """Why a ``stop_on_fault`` run stopped early, if it did."""
        self.finished = False
        """The protocol ran to its end."""
        self._k = 0

    def warm_up(self) -> None:
        self.protocol.warm_up()
        self.supervisor.warm_up()

    def _progress(self) -> float:
        return min(self._k * self.period_s / self.protocol.duration_s, 1.0)

    def _halt(self, reason: str) -> None:
        if self.stop_on_fault:
            self.stopped_by = reason
            self._stop.set()

    def tick(self, k: int, late_s: float = 0.0) -> LoopSample:
        t_s = k * self.period_s
        sup = self.supervisor
        try:
            frame = self.driver.read_frame()
        except HardwareError as exc:
            sup.link_lost(str(exc))
            self._halt(f"the glove stopped answering: {exc}")
            lost = np.full(N_FINGERS, math.nan)
            return self._publish(
                t_s,
                NO_ANGLE,
                lost,
                np.zeros((N_FINGERS, 2)),
                None,
                late_s,
                progress=self._progress(),
            )
        t_s = self.clock.now() - self._t0  # when it was read: the fit replays real intervals
        ok = sup.check_frame(frame)
        angles = np.asarray(frame.angles_rad)
        pressures = np.asarray(frame.pressures_kpa)
        if self._pause.is_set() or not ok:
            sup.vent()
            self.driver.instruct(RELAX)  # a person pauses the measurement, not only the glove
            self._fault_halts()
            return self._publish(
                t_s, NO_ANGLE, angles, pressures, None, late_s, progress=self._progress()
            )
        step = self.protocol.step(self._k, frame)
        if step is None:
            self.finished = True
            self._stop.set()
            sup.vent()
            return self._publish(t_s, NO_ANGLE, angles, pressures, None, late_s, progress=1.0)
        if step.intent is not None:
            self.driver.instruct(step.intent)
        sent = sup.command(step.command_a_kpa, step.command_b_kpa, angles, pressures)
        if sent is not None:
            self._k += 1
        self._fault_halts()
        return self._publish(
            t_s,
            step.desired_rad,
            angles,
            pressures,
            sent,
            late_s,
            progress=self._progress(),
            instruction=step.instruction,
        )

    def _fault_halts(self) -> None:
        fault = self.supervisor.fault
        if fault is not None:
            self._halt(f"the safety supervisor stopped the protocol: {fault.message}")

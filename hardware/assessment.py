"""Glove assessments on a glove, through the safety supervisor (``docs/assessments.md``).

One :class:`AssessmentProtocol` runs, in order, the tests asked for, on all five fingers at
once (at most about a minute in all):

1. **active range of motion** (12 s): both chambers vented; the patient is asked to flex
   as far as they can for 4 s, to relax for 2 s, to extend for 4 s, to relax for 2 s
   (:meth:`~hardware.driver.GloveDriver.instruct`; the simulated patient obeys). The
   largest flexion and extension the flex sensors read are the active range.
2. **passive range of motion** (about 20 s): the patient relaxed, chamber A rises at
   20 kPa/s on every finger until the finger stops bending (less than 0.01 rad in 1 s,
   after it has started) or the stated top is reached; vented for 2 s; chamber B likewise
   at 10 kPa/s. The supervisor's range is the confirmed range plus
   :data:`PASSIVE_MARGIN_RAD`, so the glove never takes a finger further.
3. **resistance index** (about 20 s): closed loop with the session's controller, the
   fingers asked for are stretched from flexion into extension at a slow and a fast speed
   (:func:`pamcore.assessment.stretch_plan`); the recorded angles and chamber pressures
   give each finger's index (:func:`pamcore.assessment.resistance_index`).

A finger the patient pushes the glove away from (``patient_push``: the supervisor vents it)
gets no passive range or index from that test, with a note saying so.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from hardware.clock import Clock
from hardware.driver import GloveDriver, SensorFrame
from hardware.loop import Action, Instruction
from hardware.protocol_run import RELAX, Protocol, ProtocolRun, ProtocolStep, ProtocolStoppedError
from hardware.safety import SafetyLimits, SafetySupervisor
from pamcore.assessment import (
    ResistanceIndex,
    StretchPlan,
    resistance_index,
    steady_peak,
    stretch_plan,
)
from pamcore.controllers import Controller, ControllerSetup, make_controller
from pamcore.model import FloatArray, PamModel
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.simulation import VELOCITY_FILTER_S, estimate_velocity

Test = Literal["active_range", "passive_range", "resistance"]
TESTS: tuple[Test, ...] = ("active_range", "passive_range", "resistance")

PASSIVE_MARGIN_RAD = 0.1
"""How far past the confirmed range the passive test may take a finger, rad (5.7°)."""
ACTIVE_EFFORT_S = 4.0
ACTIVE_RELAX_S = 2.0
PASSIVE_RISE_A_KPA_S = 20.0
PASSIVE_RISE_B_KPA_S = 10.0
PLATEAU_RAD = 0.01
PLATEAU_S = 1.0
BENDING_RAD = 0.05
"""A finger counts as bending (and so can plateau) once it moved this far."""
PASSIVE_SETTLE_S = 2.0
ZEROS = np.zeros(N_FINGERS)
ACTIVE_PARTS: tuple[tuple[Action, FloatArray], ...] = (
    ("flex", np.ones(N_FINGERS)),
    ("relax", RELAX),
    ("extend", -np.ones(N_FINGERS)),
    ("relax", RELAX),
)
"""The active test's parts, in order: the instruction and the driver's intent of each."""


@dataclass
class AssessmentOutcome:
    """What an assessment measured, per finger (thumb to little); ``None`` where not measured.

    Angles rad (both positive), the resistance index as :class:`ResistanceIndex`.
    """

    tests: tuple[Test, ...]
    active_flexion_rad: list[float] | None = None
    active_extension_rad: list[float] | None = None
    passive_flexion_rad: list[float | None] | None = None
    passive_extension_rad: list[float | None] | None = None
    resistance: list[ResistanceIndex | None] | None = None
    notes: list[str] = field(default_factory=list)


class _Phase(ABC):
    """One test: its step ``k`` counts from the test's own start; ``None`` when done."""

    @abstractmethod
    def step(self, k: int, frame: SensorFrame) -> ProtocolStep | None: ...


class _ActiveRange(_Phase):
    def __init__(self, dt: float, outcome: AssessmentOutcome) -> None:
        self.dt = dt
        self.outcome = outcome
        self.edges = np.cumsum([ACTIVE_EFFORT_S, ACTIVE_RELAX_S, ACTIVE_EFFORT_S, ACTIVE_RELAX_S])
        self.flexing: list[FloatArray] = []
        self.extending: list[FloatArray] = []

    def step(self, k: int, frame: SensorFrame) -> ProtocolStep | None:
        t = k * self.dt
        part = int(np.searchsorted(self.edges, t, side="right"))
        if part >= 4:
            flex = steady_peak(np.array(self.flexing), self.dt)
            ext = steady_peak(-np.array(self.extending), self.dt)
            self.outcome.active_flexion_rad = [float(x) for x in np.clip(flex, 0.0, None)]
            self.outcome.active_extension_rad = [float(x) for x in np.clip(ext, 0.0, None)]
            return None
        angles = np.asarray(frame.angles_rad)
        if part == 0:
            self.flexing.append(angles)
        elif part == 2:
            self.extending.append(angles)
        action, intent = ACTIVE_PARTS[part]
        said = Instruction("active_range", action, float(self.edges[part]) - t)
        return ProtocolStep(ZEROS, ZEROS, intent=intent, instruction=said)


class _PassiveRange(_Phase):
    """Chamber A's ramp, a vented pause, chamber B's ramp; each finger to its plateau."""

    def __init__(
        self,
        dt: float,
        max_a_kpa: float,
        max_b_kpa: float,
        supervisor: SafetySupervisor,
        outcome: AssessmentOutcome,
    ) -> None:
        self.dt = dt
        self.tops = (max_a_kpa, max_b_kpa)
        self.rises = (PASSIVE_RISE_A_KPA_S, PASSIVE_RISE_B_KPA_S)
        self.supervisor = supervisor
        self.outcome = outcome
        self.chamber = 0
        self.settle_until: float | None = None
        self._start_chamber()
        self.reach: list[FloatArray] = []
        self.resisted = np.zeros(N_FINGERS, dtype=bool)

    def _start_chamber(self) -> None:
        self.pressure = np.zeros(N_FINGERS)
        self.start = np.full(N_FINGERS, np.nan)
        self.done = np.zeros(N_FINGERS, dtype=bool)
        self.history: list[FloatArray] = []

    def step(self, k: int, frame: SensorFrame) -> ProtocolStep | None:
        t = k * self.dt
        if self.settle_until is not None:
            if t < self.settle_until:
                return ProtocolStep(ZEROS, ZEROS)
            self.settle_until = None
            if self.chamber == 2:
                self._finish()
                return None
            self._start_chamber()
        sign = 1.0 if self.chamber == 0 else -1.0
        reach = sign * np.asarray(frame.angles_rad)
        if np.isnan(self.start).all():
            self.start = reach.copy()
        self.history.append(reach)
        window = round(PLATEAU_S / self.dt)
        yielded = self.supervisor.yielding
        self.resisted |= yielded
        self.done |= yielded
        if len(self.history) > window:
            gained = reach - self.history[-window - 1]
            # stopped bending, once it bent at all or the top is reached (held there until
            # it settles: the finger lags the pressure)
            at_top = self.pressure >= self.tops[self.chamber]
            started = (reach - self.start >= BENDING_RAD) | at_top
            self.done |= started & (gained < PLATEAU_RAD)
        if self.done.all():
            self.reach.append(steady_peak(np.array(self.history), self.dt))
            self.chamber += 1
            self.settle_until = t + PASSIVE_SETTLE_S
            return ProtocolStep(ZEROS, ZEROS)
        rise = self.rises[self.chamber] * self.dt
        self.pressure = np.where(
            self.done, 0.0, np.minimum(self.pressure + rise, self.tops[self.chamber])
        )
        a, b = (self.pressure, ZEROS) if self.chamber == 0 else (ZEROS, self.pressure)
        return ProtocolStep(a, b, intent=RELAX)

    def _finish(self) -> None:
        flex, ext = (np.clip(r, 0.0, None) for r in self.reach)
        self.outcome.passive_flexion_rad = [
            None if self.resisted[i] else float(flex[i]) for i in range(N_FINGERS)
        ]
        self.outcome.passive_extension_rad = [
            None if self.resisted[i] else float(ext[i]) for i in range(N_FINGERS)
        ]
        self.outcome.notes += [
            f"{FINGERS[i]}: pushed against the glove in the passive test; no passive range"
            for i in np.flatnonzero(self.resisted)
        ]


class _Resistance(_Phase):
    def __init__(
        self,
        dt: float,
        plan: StretchPlan,
        tested: np.ndarray,
        controller: str,
        setup: ControllerSetup,
        model: PamModel,
        supervisor: SafetySupervisor,
        outcome: AssessmentOutcome,
    ) -> None:
        self.dt = dt
        self.plan = plan
        self.tested = tested
        self.controller_name = controller
        self.setup = setup
        self.model = model
        self.supervisor = supervisor
        self.outcome = outcome
        self.controller: Controller | None = None
        self.previous = np.zeros(N_FINGERS)
        self.velocity = np.zeros(N_FINGERS)
        n = plan.angle_rad.shape[0]
        self.angle = np.full((n, N_FINGERS), np.nan)
        self.pressure = np.full((n, N_FINGERS, 2), np.nan)
        self.resisted = np.zeros(N_FINGERS, dtype=bool)

    def warm_up(self) -> None:
        self.controller = make_controller(self.controller_name, self.setup)
        self.controller.step(ZEROS, ZEROS, ZEROS, ZEROS, ZEROS, self.dt)
        self.controller.reset()

    def step(self, k: int, frame: SensorFrame) -> ProtocolStep | None:
        p = self.plan
        if k >= p.angle_rad.shape[0]:
            self._finish()
            return None
        if self.controller is None:
            self.warm_up()
        assert self.controller is not None
        angles = np.ascontiguousarray(frame.angles_rad, dtype=np.float64)
        if k == 0:
            self.previous[:] = angles
        estimate_velocity(angles, self.previous, self.velocity, self.dt, VELOCITY_FILTER_S)
        self.angle[k] = angles
        self.pressure[k] = frame.pressures_kpa
        self.resisted |= self.supervisor.yielding
        pa, pb = self.controller.step(
            angles,
            self.velocity,
            p.angle_rad[k],
            p.velocity_rad_s[k],
            p.acceleration_rad_s2[k],
            self.dt,
        )
        off = ~self.tested
        desired = np.where(off, np.nan, p.angle_rad[k])
        return ProtocolStep(np.where(off, 0.0, pa), np.where(off, 0.0, pb), desired, RELAX)

    def _finish(self) -> None:
        p = self.plan
        index = resistance_index(
            self.model,
            self.dt,
            self.angle,
            self.pressure[:, :, 0],
            self.pressure[:, :, 1],
            p.slow,
            p.fast,
        )
        out: list[ResistanceIndex | None] = []
        for i in range(N_FINGERS):
            if not self.tested[i]:
                out.append(None)
            elif self.resisted[i]:
                out.append(None)
                self.outcome.notes.append(
                    f"{FINGERS[i]}: pushed against the glove in the resistance test; no index"
                )
            else:
                if index[i] is None:
                    self.outcome.notes.append(
                        f"{FINGERS[i]}: did not follow the stretch at two distinct speeds; no index"
                    )
                out.append(index[i])
        self.outcome.resistance = out


class AssessmentProtocol(Protocol):
    """The tests asked for, in the order of :data:`TESTS` (see the module docstring).

    Args:
        tests: which tests.
        flexion_rad: the confirmed flexion range ``(5,)`` (the resistance test's stretch
            spans a fraction of it).
        resistance_fingers: which fingers the resistance test stretches ``(5,)`` bool.
        controller, setup: the closed loop of the resistance test.
        model: the glove's own model (the identified twin's PAMs), for the index.
        passive_max_a_kpa, passive_max_b_kpa: the passive test's stated tops, kPa.
    """

    name = "assessment"

    def __init__(
        self,
        tests: tuple[Test, ...],
        flexion_rad: FloatArray,
        resistance_fingers: np.ndarray,
        controller: str,
        setup: ControllerSetup,
        model: PamModel,
        passive_max_a_kpa: float,
        passive_max_b_kpa: float,
        dt_s: float = 0.01,
    ) -> None:
        self.tests = tuple(t for t in TESTS if t in tests)
        self.flexion_rad = np.asarray(flexion_rad, dtype=np.float64)
        self.resistance_fingers = np.asarray(resistance_fingers, dtype=bool)
        self.controller = controller
        self.setup = setup
        self.model = model
        self.passive_tops = (passive_max_a_kpa, passive_max_b_kpa)
        self.dt = dt_s
        self.plan = stretch_plan(np.where(self.resistance_fingers, self.flexion_rad, 0.0), dt_s)
        self.outcome = AssessmentOutcome(self.tests)
        self.duration_s = sum(self._planned_s(t) for t in self.tests)
        self._phases: list[_Phase] = []
        self._phase = 0
        self._phase_start = 0

    def _planned_s(self, test: Test) -> float:
        if test == "active_range":
            return 2 * (ACTIVE_EFFORT_S + ACTIVE_RELAX_S)
        if test == "passive_range":
            a, b = self.passive_tops
            return (
                a / PASSIVE_RISE_A_KPA_S
                + b / PASSIVE_RISE_B_KPA_S
                + 2 * (PLATEAU_S + PASSIVE_SETTLE_S)
            )
        return self.plan.duration_s

    def attach(self, supervisor: SafetySupervisor) -> None:
        phases: list[_Phase] = []
        for t in self.tests:
            if t == "active_range":
                phases.append(_ActiveRange(self.dt, self.outcome))
            elif t == "passive_range":
                phases.append(_PassiveRange(self.dt, *self.passive_tops, supervisor, self.outcome))
            else:
                phases.append(
                    _Resistance(
                        self.dt,
                        self.plan,
                        self.resistance_fingers,
                        self.controller,
                        self.setup,
                        self.model,
                        supervisor,
                        self.outcome,
                    )
                )
        self._phases = phases
        self._relaxed = [Instruction(t) for t in self.tests]

    def warm_up(self) -> None:
        for phase in self._phases:
            if isinstance(phase, _Resistance):
                phase.warm_up()

    def step(self, k: int, frame: SensorFrame) -> ProtocolStep | None:
        while self._phase < len(self._phases):
            got = self._phases[self._phase].step(k - self._phase_start, frame)
            if got is not None:
                # the patient's screen names the test where the patient stays relaxed
                if got.instruction is None:
                    return replace(got, instruction=self._relaxed[self._phase])
                return got
            self._phase += 1
            self._phase_start = k
        return None

    def result(self) -> AssessmentOutcome:
        return self.outcome


def assessment_limits(flexion_rad: FloatArray, extension_rad: FloatArray) -> SafetyLimits:
    """The supervisor's limits for an assessment: the confirmed range plus
    :data:`PASSIVE_MARGIN_RAD`, and yielding to a patient who pushes against the glove."""
    margin = PASSIVE_MARGIN_RAD
    return SafetyLimits(
        flexion_limit_rad=np.asarray(flexion_rad) + margin,
        extension_limit_rad=np.asarray(extension_rad) + margin,
        yield_to_push=True,
    )


def make_assessment(
    tests: tuple[Test, ...],
    flexion_rad: FloatArray,
    extension_rad: FloatArray,
    resistance_fingers: np.ndarray,
    model: PamModel,
    controller: str,
    nodes: int = 10,
    seed: int = 0,
    passive_max_a_kpa: float = 150.0,
    passive_max_b_kpa: float = 50.0,
) -> tuple[AssessmentProtocol, ControllerSetup, SafetyLimits]:
    """The assessment of a patient with this confirmed range: its protocol, the resistance
    test's controller setup (RBF centres over the stretch) and the supervisor's limits."""
    flex = np.asarray(flexion_rad, dtype=np.float64)
    tested = np.asarray(resistance_fingers, dtype=bool)
    plan = stretch_plan(np.where(tested, flex, 0.0))
    setup = ControllerSetup(
        model,
        np.stack([plan.angle_rad, plan.velocity_rad_s], axis=2),
        nodes=nodes,
        seed=seed,
        flexion_rad=flex,
        extension_rad=np.asarray(extension_rad),
    )
    protocol = AssessmentProtocol(
        tests, flex, tested, controller, setup, model, passive_max_a_kpa, passive_max_b_kpa
    )
    return protocol, setup, assessment_limits(flex, extension_rad)


def run_assessment(
    driver: GloveDriver, supervisor: SafetySupervisor, protocol: AssessmentProtocol, clock: Clock
) -> AssessmentOutcome:
    """Run ``protocol`` on ``driver`` (connected) in this thread, stopping at a fault.

    Raises:
        ProtocolStoppedError: naming the alarm, if the supervisor latched one.
    """
    run = ProtocolRun(driver, protocol, supervisor, protocol.dt, clock, stop_on_fault=True)
    run.warm_up()
    try:
        run.run()
    finally:
        supervisor.vent()
    if run.stopped_by is not None:
        raise ProtocolStoppedError(run.stopped_by, protocol.result())
    return protocol.result()

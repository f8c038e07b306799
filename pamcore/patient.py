"""A simulated patient on the twin: voluntary torque, intent and fatigue, per finger.

The twin's finger already carries the patient's passive load (stiffness, damping, inertia)
and the spastic term (``pamcore.plant``). This module adds what the patient does by
themselves:

* a **voluntary torque capacity** per finger and direction, N·m: the largest torque the
  patient's own muscles put on the finger, flexing (positive) or extending;
* an **intent** per finger in [-1, 1]: the fraction of that capacity the patient tries to
  use, positive to flex, negative to extend (0: relaxed). It is an input, set by whoever
  plays the patient: an assessment's instruction, an active-training scenario;
* **fatigue** f in [0, 1) per finger: effort wears the capacity down and rest restores it,

      df/dt = e·(1 − f)/τ_fatigue − (1 − e)·f/τ_recovery,      e = |intent|
      τ_voluntary = intent · capacity(direction) · (1 − f)

  so a maximal effort held for t seconds leaves exp(−t/τ_fatigue) of the capacity, and
  rest brings it back with τ_recovery. It is advanced exactly over each step (the effort
  is held over the step), so any step length gives the same curve.

The voluntary torque enters Eq. (21) beside the pressure torque (``pamcore.plant``,
column ``VOLUNTARY`` of the state). ``docs/plant.md`` ("The simulated patient") gives the
defaults and where they come from.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

FATIGUE_TIME_CONSTANT_S = 90.0
"""Default τ_fatigue: a maximal effort held for a minute leaves about half its capacity
(exp(−60/90) = 0.51), as a sustained maximal grip does (endurance curves of the forearm
flexors: Frey-Law and Avin 2010, Ergonomics 53(1), about 50 % of MVC at 60 s)."""
RECOVERY_TIME_CONSTANT_S = 300.0
"""Default τ_recovery: most of the lost capacity returns within several minutes of rest
(an estimate in the range those endurance studies report; no single source)."""
MAX_CAPACITY_N_M = 1.0
"""Upper bound accepted for a capacity, N·m: far above what a PAM glove's finger sees
(the PAM itself exerts 0.15 N·m at 180 kPa)."""


def _five(name: str, value: npt.ArrayLike) -> FloatArray:
    arr = np.array(np.broadcast_to(np.asarray(value, dtype=np.float64), (N_FINGERS,)))
    for v in arr:
        require_finite_in_range(name, float(v), 0.0, MAX_CAPACITY_N_M)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class PatientParameters:
    """What a simulated patient can do by themselves; capacities ``(5,)``.

    Attributes:
        flexion_capacity_n_m: the largest voluntary flexing torque, N·m, ≥ 0.
        extension_capacity_n_m: the largest voluntary extending torque, N·m, ≥ 0.
        fatigue_time_constant_s: τ_fatigue, s.
        recovery_time_constant_s: τ_recovery, s.
    """

    flexion_capacity_n_m: FloatArray
    extension_capacity_n_m: FloatArray
    fatigue_time_constant_s: float = FATIGUE_TIME_CONSTANT_S
    recovery_time_constant_s: float = RECOVERY_TIME_CONSTANT_S

    def __post_init__(self) -> None:
        for name in ("flexion_capacity_n_m", "extension_capacity_n_m"):
            object.__setattr__(self, name, _five(name, getattr(self, name)))
        for name in ("fatigue_time_constant_s", "recovery_time_constant_s"):
            require_finite_in_range(name, getattr(self, name), 1.0, 1e5)

    @staticmethod
    def paralysed() -> PatientParameters:
        """No voluntary torque at all: the hand the twin has always had."""
        return PatientParameters(np.zeros(N_FINGERS), np.zeros(N_FINGERS))


def fatigue_step(
    fatigue: FloatArray,
    effort: FloatArray,
    dt_s: float,
    fatigue_time_constant_s: float,
    recovery_time_constant_s: float,
) -> FloatArray:
    """Fatigue after ``dt_s`` s of ``effort`` (|intent|, ``(5,)``, held), exactly.

    The law is linear in f for a held effort e: df/dt = a − (a + b)·f with a = e/τ_f and
    b = (1 − e)/τ_r, so f(t + dt) = f∞ + (f − f∞)·exp(−(a + b)·dt), f∞ = a/(a + b).
    """
    e = np.clip(np.asarray(effort, dtype=np.float64), 0.0, 1.0)
    a = e / fatigue_time_constant_s
    rate = a + (1.0 - e) / recovery_time_constant_s  # > 0: both time constants are finite
    steady = a / rate
    return np.asarray(steady + (fatigue - steady) * np.exp(-rate * dt_s), dtype=np.float64)


@dataclass
class SimulatedPatient:
    """A patient's voluntary side, stepped with the twin (``DigitalTwin(patient=...)``)."""

    parameters: PatientParameters
    intent: FloatArray = field(default_factory=lambda: np.zeros(N_FINGERS))
    """Per finger in [-1, 1]: positive tries to flex, negative to extend (set by
    :meth:`set_intent`)."""
    fatigue: FloatArray = field(default_factory=lambda: np.zeros(N_FINGERS))
    """Per finger in [0, 1): the fraction of the capacity effort has worn away."""

    def set_intent(self, intent: npt.ArrayLike) -> None:
        """What the patient tries to do from now on, ``(5,)`` (or one for all) in [-1, 1].

        Raises:
            ParameterError: for a value outside [-1, 1] or not finite.
        """
        arr = np.array(np.broadcast_to(np.asarray(intent, dtype=np.float64), (N_FINGERS,)))
        if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > 1.0):
            raise ParameterError("intent", f"must be {N_FINGERS} numbers in [-1, 1], got {arr}")
        self.intent = arr

    def capacity_n_m(self) -> tuple[FloatArray, FloatArray]:
        """What is left of the flexion and extension capacity now, N·m, ``(5,)`` each."""
        left = 1.0 - self.fatigue
        p = self.parameters
        return p.flexion_capacity_n_m * left, p.extension_capacity_n_m * left

    def torque_n_m(self) -> FloatArray:
        """The voluntary torque now (flexing positive), N·m, ``(5,)``."""
        flex, ext = self.capacity_n_m()
        i = self.intent
        return np.asarray(np.where(i > 0.0, i * flex, i * ext), dtype=np.float64)

    def advance(self, dt_s: float) -> FloatArray:
        """The torque to hold over the next ``dt_s`` s, then fatigue advanced by ``dt_s``."""
        torque = self.torque_n_m()
        p = self.parameters
        self.fatigue = fatigue_step(
            self.fatigue,
            np.abs(self.intent),
            dt_s,
            p.fatigue_time_constant_s,
            p.recovery_time_constant_s,
        )
        return torque

    def rest(self) -> None:
        """Relaxed and rested: no intent, no fatigue."""
        self.intent = np.zeros(N_FINGERS)
        self.fatigue = np.zeros(N_FINGERS)

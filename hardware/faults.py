"""Fault injection on a glove's time line, shared by the simulated glove and the emulator."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hardware.config import FaultSpec
from pamcore.model import FloatArray


class FaultInjector:
    """Applies :class:`~hardware.config.FaultSpec` faults at ``t_s`` seconds since start."""

    def __init__(self, faults: Sequence[FaultSpec]) -> None:
        self.faults = tuple(faults)
        self._stuck_angle: dict[int, float] = {}
        self._stuck_valve: dict[int, float] = {}

    def _active(self, kind: str, t_s: float) -> list[FaultSpec]:
        if not self.faults:  # the common case, on every read
            return []
        return [f for f in self.faults if f.kind == kind and f.active(t_s)]

    def disconnected(self, t_s: float) -> bool:
        """Whether the glove has stopped answering."""
        return bool(self._active("disconnect", t_s))

    def pressures(self, t_s: float, pressure_a_kpa: FloatArray) -> FloatArray:
        """Chamber-A pressures the valves really apply: stuck valves hold, leaks lose."""
        a = np.array(pressure_a_kpa, dtype=np.float64)
        if not self.faults:
            return a
        for f in self._active("stuck_valve", t_s):
            a[f.finger] = self._stuck_valve.setdefault(f.finger, float(a[f.finger]))
        for f in self._active("leaking_valve", t_s):
            a[f.finger] *= 1.0 - min(max(f.magnitude, 0.0), 1.0)
        for f in self._active("pressure_oscillation", t_s):
            a[f.finger] = max(a[f.finger] + _swing(f, t_s), 0.0)
        return a

    def angles(self, t_s: float, angles_rad: FloatArray) -> FloatArray:
        """What the flex sensors report: dropouts read NaN, stuck ones freeze, spikes add."""
        out = np.array(angles_rad, dtype=np.float64)
        if not self.faults:
            return out
        for f in self._active("sensor_dropout", t_s):
            out[f.finger] = np.nan
        for f in self._active("stuck_sensor", t_s):
            out[f.finger] = self._stuck_angle.setdefault(f.finger, float(out[f.finger]))
        for f in self._active("noise_spike", t_s):
            out[f.finger] += f.magnitude
        for f in self._active("angle_oscillation", t_s):
            out[f.finger] += _swing(f, t_s)
        return out


def _swing(fault: FaultSpec, t_s: float) -> float:
    """A sine of the fault's magnitude and frequency, from zero at its start."""
    return fault.magnitude * math.sin(2.0 * math.pi * fault.frequency_hz * (t_s - fault.start_s))

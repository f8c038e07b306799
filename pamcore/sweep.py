"""Quasi-static pressure sweeps: what the rig reaches, and its hysteresis loop.

The sweep a lab runs on a worn glove to read its range (Table 2) and its
hysteresis: chamber A stepped up from vented to its maximum and back down,
each level held until the finger settles, then chamber B likewise; the reading
at each level is the flex sensor's mean over the hold's last second. The same
sweep, run on the twin, checks it against Table 2 (``pamdash bench sweep``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pamcore.model import FloatArray
from pamcore.parameters import CHAMBER_A_MAX_KPA, CHAMBER_B_MAX_KPA, FINGERS, N_FINGERS
from pamcore.plant import DigitalTwin
from pamcore.plant_config import PlantConfig

SWEEP_STEP_KPA = 10.0
"""Pressure step of chamber A's sweep; chamber B's is a third of it."""
SWEEP_HOLD_S = 5.0
"""Hold per level: several of the worn finger's mechanical time constants (J/c, K/c)."""
SWEEP_DT_S = 0.01
GAP_PRESSURE_KPA = 90.0
"""Where the hysteresis loop's width is read: half of chamber A's range."""


@dataclass(frozen=True)
class SweepResult:
    """One sweep: levels (kPa) and settled readings (rad), ``(m, 5)`` per branch."""

    pressure_a_kpa: FloatArray
    rising_rad: FloatArray
    falling_rad: FloatArray
    pressure_b_kpa: FloatArray
    extension_rad: FloatArray

    @property
    def flexion_at_max_rad(self) -> FloatArray:
        """Flexion with chamber A at its maximum, rad."""
        return np.asarray(self.rising_rad[-1])

    @property
    def extension_at_max_rad(self) -> FloatArray:
        """Extension (positive) with chamber B at its maximum, rad."""
        return np.asarray(-self.extension_rad[-1])

    @property
    def hysteresis_gap_rad(self) -> FloatArray:
        """Falling minus rising branch at :data:`GAP_PRESSURE_KPA`, rad."""
        k = int(np.argmin(np.abs(self.pressure_a_kpa - GAP_PRESSURE_KPA)))
        return np.asarray(self.falling_rad[k] - self.rising_rad[k])

    def as_dict(self) -> dict[str, dict[str, float]]:
        """Per finger: ``flexion_at_max_rad``, ``extension_at_max_rad``, ``hysteresis_gap_rad``."""
        return {
            name: {
                "flexion_at_max_rad": float(self.flexion_at_max_rad[i]),
                "extension_at_max_rad": float(self.extension_at_max_rad[i]),
                "hysteresis_gap_rad": float(self.hysteresis_gap_rad[i]),
            }
            for i, name in enumerate(FINGERS)
        }


def hold_reading(twin: DigitalTwin, pa: float, pb: float, hold_s: float) -> FloatArray:
    """Hold chambers A and B (kPa, every finger) for ``hold_s``; the sensor's mean over the
    hold's last second (the whole hold if shorter), rad ``(5,)``."""
    steps = round(hold_s / SWEEP_DT_S)
    tail = min(steps, round(1.0 / SWEEP_DT_S))
    a = np.full(N_FINGERS, pa)
    b = np.full(N_FINGERS, pb)
    readings = np.empty((steps, N_FINGERS))
    for j in range(steps):
        twin.step(a, b, SWEEP_DT_S)
        readings[j] = twin.measure()[0]
    return np.asarray(readings[-tail:].mean(axis=0))


def quasi_static_sweep(
    plant: PlantConfig,
    seed: int = 0,
    step_kpa: float = SWEEP_STEP_KPA,
    hold_s: float = SWEEP_HOLD_S,
) -> SweepResult:
    """Chamber A up to 180 kPa and back down, then chamber B up to 60 kPa, on the twin."""
    twin = DigitalTwin(plant, seed)
    up = np.arange(0.0, CHAMBER_A_MAX_KPA + 1e-9, step_kpa)
    rising = np.array([hold_reading(twin, p, 0.0, hold_s) for p in up])
    falling = np.array([hold_reading(twin, p, 0.0, hold_s) for p in up[::-1]])[::-1]
    up_b = np.arange(0.0, CHAMBER_B_MAX_KPA + 1e-9, step_kpa / 3.0)
    extension = np.array([hold_reading(twin, 0.0, p, hold_s) for p in up_b])
    return SweepResult(up, rising, falling, up_b, extension)

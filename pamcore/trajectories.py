"""Desired trajectories: the paper's test sine, passive flexion/extension, playback.

Every trajectory evaluates vectorised over time: ``evaluate(t)`` with ``t`` of
shape ``(n,)`` returns angle, velocity and acceleration, each ``(n, 5)``,
in rad, rad/s and rad/s².
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy import signal

from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

Evaluation = tuple[FloatArray, FloatArray, FloatArray]


class Trajectory(ABC):
    """A desired finger trajectory for five fingers.

    ``live`` trajectories (a healthy hand streaming its angles) are not known ahead:
    the control loop asks them one period at a time, at that period's time.
    """

    live: ClassVar[bool] = False

    @abstractmethod
    def evaluate(self, t_s: FloatArray) -> Evaluation:
        """Angle, velocity and acceleration at times ``t_s``, each ``(n, 5)``."""

    def bounds(self) -> tuple[FloatArray, FloatArray] | None:
        """The highest and lowest angle it ever asks of each finger, ``(5,)`` each, rad
        (the prescription a finger must not overshoot); ``None`` if not known ahead."""
        return None


@dataclass(frozen=True)
class PaperSine(Trajectory):
    """Section 4.3's test signal, y_d = 0.5 sin(πt) + 0.5, on every finger."""

    amplitude_rad: float = 0.5
    offset_rad: float = 0.5
    angular_frequency_rad_s: float = math.pi

    def evaluate(self, t_s: FloatArray) -> Evaluation:
        t = np.asarray(t_s, dtype=np.float64)[:, None]
        w = self.angular_frequency_rad_s
        a = self.amplitude_rad
        ones = np.ones((1, N_FINGERS))
        pos = (a * np.sin(w * t) + self.offset_rad) * ones
        vel = (a * w * np.cos(w * t)) * ones
        acc = (-a * w * w * np.sin(w * t)) * ones
        return pos, vel, acc

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        a = abs(self.amplitude_rad)
        return np.full(N_FINGERS, self.offset_rad + a), np.full(N_FINGERS, self.offset_rad - a)


def _min_jerk(tau: FloatArray) -> Evaluation:
    """Minimum-jerk blend 0 → 1 over τ ∈ [0, 1], and its first two τ-derivatives."""
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


@dataclass(frozen=True)
class PassiveTrajectory(Trajectory):
    """Repetitive flexion/extension: flex, hold at peak, extend, hold at rest.

    Each ramp is a minimum-jerk profile, so angle, velocity and acceleration
    are continuous and start and end at zero. Defaults are Section 4.4's:
    1.2 rad peak and a 25 s cycle.

    Attributes:
        peak_rad: peak flexion per finger, ``(5,)``; 0 leaves a finger at rest.
        period_s: one whole cycle, holds included.
        hold_peak_s, hold_rest_s: holds at the peak and at rest, within the cycle.
        repetitions: cycles to run, then rest; ``None`` repeats for ever.
    """

    peak_rad: FloatArray = field(default_factory=lambda: np.full(N_FINGERS, 1.2))
    period_s: float = 25.0
    hold_peak_s: float = 0.0
    hold_rest_s: float = 0.0
    repetitions: int | None = None

    def __post_init__(self) -> None:
        peak = np.asarray(self.peak_rad, dtype=np.float64)
        if peak.shape != (N_FINGERS,):
            raise ParameterError("peak_rad", f"must have one value per finger ({N_FINGERS})")
        for v in peak:
            require_finite_in_range("peak_rad", float(v), 0.0, math.pi)
        object.__setattr__(self, "peak_rad", peak)
        require_finite_in_range("period_s", self.period_s, 0.0, 3600.0, low_inclusive=False)
        require_finite_in_range("hold_peak_s", self.hold_peak_s, 0.0, self.period_s)
        require_finite_in_range("hold_rest_s", self.hold_rest_s, 0.0, self.period_s)
        if self.ramp_s <= 0.0:
            raise ParameterError("period_s", "must be longer than hold_peak_s + hold_rest_s")
        if self.repetitions is not None and self.repetitions < 1:
            raise ParameterError("repetitions", f"must be >= 1, got {self.repetitions}")

    @property
    def ramp_s(self) -> float:
        """Duration of one flexion (or extension) ramp."""
        return (self.period_s - self.hold_peak_s - self.hold_rest_s) / 2.0

    @property
    def duration_s(self) -> float | None:
        """Total duration, or ``None`` if it repeats for ever."""
        return None if self.repetitions is None else self.repetitions * self.period_s

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        return self.peak_rad.copy(), np.zeros(N_FINGERS)

    def evaluate(self, t_s: FloatArray) -> Evaluation:
        t = np.asarray(t_s, dtype=np.float64)
        ramp = self.ramp_s
        phase = np.mod(np.maximum(t, 0.0), self.period_s)
        up = phase < ramp
        hold = (phase >= ramp) & (phase < ramp + self.hold_peak_s)
        down = (phase >= ramp + self.hold_peak_s) & (phase < 2 * ramp + self.hold_peak_s)
        tau = np.where(
            up, phase / ramp, np.where(down, (phase - ramp - self.hold_peak_s) / ramp, 0)
        )
        s, ds, dds = _min_jerk(np.clip(tau, 0.0, 1.0))
        frac = np.where(up, s, np.where(hold, 1.0, np.where(down, 1.0 - s, 0.0)))
        dfrac = np.where(up, ds, np.where(down, -ds, 0.0)) / ramp
        ddfrac = np.where(up, dds, np.where(down, -dds, 0.0)) / ramp**2
        active = (t >= 0.0) if self.duration_s is None else (t >= 0.0) & (t < self.duration_s)
        peak = self.peak_rad[None, :]
        gate = active[:, None]
        return (
            np.where(gate, frac[:, None] * peak, 0.0),
            np.where(gate, dfrac[:, None] * peak, 0.0),
            np.where(gate, ddfrac[:, None] * peak, 0.0),
        )


@dataclass(frozen=True)
class RecordedTrajectory(Trajectory):
    """Playback of a recorded trajectory: resampled uniformly, low-pass filtered.

    Filtering is zero-phase (forward-backward Butterworth), so playback has no
    delay; velocity and acceleration are differentiated from the filtered
    angles. Outside the recording, the first and last samples hold.
    """

    times_s: FloatArray
    angles_rad: FloatArray
    rate_hz: float = 100.0
    cutoff_hz: float = 5.0
    _grid: FloatArray = field(init=False, repr=False)
    _pos: FloatArray = field(init=False, repr=False)
    _vel: FloatArray = field(init=False, repr=False)
    _acc: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=np.float64)
        a = np.asarray(self.angles_rad, dtype=np.float64)
        if t.ndim != 1 or a.shape != (t.shape[0], N_FINGERS):
            raise ParameterError("angles_rad", f"must be (n, {N_FINGERS}) with n = len(times_s)")
        if t.shape[0] < 2:
            raise ParameterError("times_s", "needs at least two samples")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
            raise ParameterError("angles_rad", "must be finite (no NaN or inf)")
        if np.any(np.diff(t) <= 0):
            raise ParameterError("times_s", "must be strictly increasing")
        require_finite_in_range("rate_hz", self.rate_hz, 0.0, 10_000.0, low_inclusive=False)
        require_finite_in_range(
            "cutoff_hz",
            self.cutoff_hz,
            0.0,
            self.rate_hz / 2.0,
            low_inclusive=False,
            high_inclusive=False,
        )
        grid = np.arange(t[0], t[-1] + 0.5 / self.rate_hz, 1.0 / self.rate_hz)
        pos = np.column_stack([np.interp(grid, t, a[:, i]) for i in range(N_FINGERS)])
        sos = signal.butter(2, self.cutoff_hz, fs=self.rate_hz, output="sos")
        if grid.shape[0] > 3 * 2 * sos.shape[0]:
            pos = signal.sosfiltfilt(sos, pos, axis=0)
        dt = 1.0 / self.rate_hz
        vel = np.gradient(pos, dt, axis=0)
        acc = np.gradient(vel, dt, axis=0)
        object.__setattr__(self, "_grid", grid)
        object.__setattr__(self, "_pos", pos)
        object.__setattr__(self, "_vel", vel)
        object.__setattr__(self, "_acc", acc)

    @property
    def duration_s(self) -> float:
        return float(self._grid[-1] - self._grid[0])

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        return self._pos.max(axis=0), self._pos.min(axis=0)

    def evaluate(self, t_s: FloatArray) -> Evaluation:
        t = np.asarray(t_s, dtype=np.float64) + self._grid[0]
        inside = ((t >= self._grid[0]) & (t <= self._grid[-1]))[:, None]

        def interp(arr: FloatArray) -> FloatArray:
            return np.column_stack([np.interp(t, self._grid, arr[:, i]) for i in range(N_FINGERS)])

        return (
            interp(self._pos),
            np.where(inside, interp(self._vel), 0.0),
            np.where(inside, interp(self._acc), 0.0),
        )

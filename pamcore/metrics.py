"""Tracking statistics per finger, as Section 4.3 and Table 3 report them.

Table 3's third column is headed "mean square error / rad". Its values (about
0.12 rad) exceed the mean absolute error (about 0.07 rad) and carry the unit
of an angle, so it cannot be a mean of squares (rad²) and must be the *root*
mean square error: RMSE ≥ mean |e| always holds. We report it as ``rmse_rad``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from pamcore.model import FloatArray
from pamcore.parameters import FINGERS

WINDOW_S = 20.0
"""Section 4.3: the first 20 s (initial) and the last 20 s (stable tracking)."""


@dataclass(frozen=True)
class ErrorStatistics:
    """Absolute tracking error statistics of one finger, rad."""

    max_error_rad: float
    mean_error_rad: float
    rmse_rad: float

    def as_dict(self) -> dict[str, float]:
        return {
            "max_error_rad": self.max_error_rad,
            "mean_error_rad": self.mean_error_rad,
            "rmse_rad": self.rmse_rad,
        }


def error_statistics(error_rad: FloatArray) -> list[ErrorStatistics]:
    """Max |e|, mean |e| and RMSE per column of ``error_rad`` ``(n, fingers)``."""
    e = np.abs(np.asarray(error_rad, dtype=np.float64))
    mx = e.max(axis=0)
    mean = e.mean(axis=0)
    rmse = np.sqrt(np.mean(e * e, axis=0))
    return [
        ErrorStatistics(float(a), float(b), float(c))
        for a, b, c in zip(mx, mean, rmse, strict=True)
    ]


@dataclass(frozen=True)
class FingerStatistics:
    """Whole-run, initial-window and stable-window statistics of one finger."""

    whole: ErrorStatistics
    initial: ErrorStatistics
    stable: ErrorStatistics

    def as_dict(self) -> dict[str, object]:
        return {
            **self.whole.as_dict(),
            "initial": self.initial.as_dict(),
            "stable": self.stable.as_dict(),
        }


def tracking_statistics(
    t_s: FloatArray,
    desired_rad: FloatArray,
    measured_rad: FloatArray,
    window_s: float = WINDOW_S,
) -> dict[str, FingerStatistics]:
    """Statistics per finger name for the whole run and its first and last ``window_s``."""
    t = np.asarray(t_s)
    err = np.asarray(desired_rad) - np.asarray(measured_rad)
    first = t < t[0] + window_s
    last = t > t[-1] - window_s
    whole, initial, stable = (error_statistics(err[mask]) for mask in (slice(None), first, last))
    return {
        name: FingerStatistics(whole[i], initial[i], stable[i])
        for i, name in enumerate(FINGERS[: err.shape[1]])
    }


OSCILLATION_CUTOFF_HZ = 1.0
"""Above this a tracking error or a chamber command is oscillation, not tracking: the
passive protocol's fastest content is a 25 s cycle and the paper sine's 0.5 Hz."""


def high_passed_rms(
    signal_: FloatArray, dt_s: float, cutoff_hz: float = OSCILLATION_CUTOFF_HZ
) -> FloatArray:
    """RMS per column of ``signal_`` ``(n, k)`` above ``cutoff_hz``.

    Zero-phase (forward-backward) second-order Butterworth high-pass: what is
    left is what a limit cycle or jitter puts there, the tracking itself is gone.
    """
    sos = butter(2, cutoff_hz, "highpass", fs=1.0 / dt_s, output="sos")
    x = np.asarray(signal_, dtype=np.float64)
    return np.asarray(np.sqrt(np.mean(sosfiltfilt(sos, x, axis=0) ** 2, axis=0)))


def reversal_error_ratio(
    t_s: FloatArray,
    desired_rad: FloatArray,
    measured_rad: FloatArray,
    half_width_s: float = 1.5,
) -> FloatArray:
    """Mean |e| within ±``half_width_s`` of the desired direction's reversals over the mean
    elsewhere, per column.

    A reversal is a sign change of the desired velocity (held through its zeros), the
    "inflation–deflation transition" where Section 4.3 finds the largest errors.
    """
    t = np.asarray(t_s, dtype=np.float64)
    yd = np.asarray(desired_rad, dtype=np.float64)
    err = np.abs(yd - np.asarray(measured_rad, dtype=np.float64))
    ratios = np.empty(yd.shape[1])
    for i in range(yd.shape[1]):
        step = np.diff(yd[:, i])
        moving = np.flatnonzero(np.abs(step) > 1e-12)
        direction = np.sign(step[moving])
        flips = moving[1:][direction[1:] != direction[:-1]]
        near = np.zeros(t.shape[0], dtype=bool)
        for k in flips:
            near |= np.abs(t - t[k]) <= half_width_s
        far = ~near
        ratios[i] = err[near, i].mean() / err[far, i].mean() if near.any() and far.any() else 0.0
    return ratios

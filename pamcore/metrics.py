"""Tracking statistics per finger, as Section 4.3 and Table 3 report them.

Table 3's third column is headed "mean square error / rad". Its values (about
0.12 rad) exceed the mean absolute error (about 0.07 rad) and carry the unit
of an angle, so it cannot be a mean of squares (rad²) and must be the *root*
mean square error: RMSE ≥ mean |e| always holds. We report it as ``rmse_rad``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal
from scipy.signal import butter, sosfiltfilt

from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS

WINDOW_S = 20.0
"""Section 4.3: the first 20 s (initial) and the last 20 s (stable tracking)."""

OSCILLATION_CUTOFF_HZ = 1.0
"""Above this the twin issue calls tracking error and command a limit cycle, not tracking:
the prescribed motions (a 2 s sine, a 25 s passive cycle) have next to nothing there."""

MIN_CUTOFF_PERIODS = 2.0
"""The oscillation measure needs at least this many periods of the cut-off."""

SPECTRUM_SEGMENT_S = 10.0
"""Welch segments for the dominant frequency: 0.1 Hz resolution."""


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


def last_window(t_s: FloatArray, window_s: float) -> np.ndarray:
    """Mask of the samples in the last ``window_s`` of ``t_s`` (all of them if shorter)."""
    t = np.asarray(t_s)
    return np.asarray(t > t[-1] - window_s)


def tracking_statistics(
    t_s: FloatArray,
    desired_rad: FloatArray,
    measured_rad: FloatArray,
    window_s: float = WINDOW_S,
    stable_window_s: float | None = None,
) -> dict[str, FingerStatistics]:
    """Statistics per finger name for the whole run, its first ``window_s`` and its last
    ``stable_window_s`` (``window_s`` unless given)."""
    t = np.asarray(t_s)
    err = np.asarray(desired_rad) - np.asarray(measured_rad)
    first = t < t[0] + window_s
    last = last_window(t, window_s if stable_window_s is None else stable_window_s)
    whole, initial, stable = (error_statistics(err[mask]) for mask in (slice(None), first, last))
    return {
        name: FingerStatistics(whole[i], initial[i], stable[i])
        for i, name in enumerate(FINGERS[: err.shape[1]])
    }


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


@dataclass(frozen=True)
class OscillationStatistics:
    """What lies above :data:`OSCILLATION_CUTOFF_HZ` in one finger's tracking.

    Attributes:
        hf_rms_rad: RMS of the tracking error, high-passed, rad.
        hf_command_rms_kpa: RMS of the chamber-A command, high-passed, kPa.
        dominant_hz: the frequency above the cut-off where the high-passed
            error's spectrum peaks, Hz.
    """

    hf_rms_rad: float
    hf_command_rms_kpa: float
    dominant_hz: float

    def as_dict(self) -> dict[str, float]:
        return {
            "hf_rms_rad": self.hf_rms_rad,
            "hf_command_rms_kpa": self.hf_command_rms_kpa,
            "dominant_hz": self.dominant_hz,
        }


def oscillation_samples_needed(dt_s: float, cutoff_hz: float = OSCILLATION_CUTOFF_HZ) -> int:
    """Fewest samples :func:`oscillation_statistics` accepts: :data:`MIN_CUTOFF_PERIODS`
    periods of the cut-off."""
    return max(round(MIN_CUTOFF_PERIODS / (cutoff_hz * dt_s)), 16)


def oscillation_statistics(
    dt_s: float,
    error_rad: FloatArray,
    command_a_kpa: FloatArray,
    cutoff_hz: float = OSCILLATION_CUTOFF_HZ,
) -> list[OscillationStatistics]:
    """The twin issue's limit-cycle measure per column of ``(n, fingers)`` samples.

    Error and chamber-A command are high-passed at ``cutoff_hz`` (second-order
    Butterworth run forwards and backwards, so zero-phase, as
    :func:`scipy.signal.sosfiltfilt` does) and their RMS taken; the dominant
    frequency is the peak of the high-passed error's Welch spectrum above the
    cut-off. Give it the stable window only: the start-up transient is not an
    oscillation.

    Raises:
        ParameterError: for a bad period or cut-off, or fewer samples than the
            filter needs (a few periods of the cut-off).
    """
    require_finite_in_range("dt_s", dt_s, 0.0, 1.0, low_inclusive=False)
    fs = 1.0 / dt_s
    require_finite_in_range(
        "cutoff_hz", cutoff_hz, 0.0, fs / 2.0, low_inclusive=False, high_inclusive=False
    )
    e = np.asarray(error_rad, dtype=np.float64)
    u = np.asarray(command_a_kpa, dtype=np.float64)
    sos = signal.butter(2, cutoff_hz, btype="highpass", fs=fs, output="sos")
    need = oscillation_samples_needed(dt_s, cutoff_hz)
    if e.ndim != 2 or u.shape != e.shape or e.shape[0] < need:
        raise ParameterError("error_rad", f"must be (n >= {need}, fingers), as command_a_kpa")
    e_hf = signal.sosfiltfilt(sos, e, axis=0)
    freq, power = signal.welch(
        e_hf, fs=fs, nperseg=min(e.shape[0], round(SPECTRUM_SEGMENT_S * fs)), axis=0
    )
    above = freq >= cutoff_hz
    dominant = freq[above][np.argmax(power[above], axis=0)]
    rms_e = np.sqrt(np.mean(e_hf * e_hf, axis=0))
    rms_u = high_passed_rms(u, dt_s, cutoff_hz)
    return [
        OscillationStatistics(float(a), float(b), float(c))
        for a, b, c in zip(rms_e, rms_u, dominant, strict=True)
    ]

"""A streaming detector of sustained oscillation above 1 Hz, for the safety supervisor.

A controller that rings (a limit cycle with the valve lag, an adaptive gain grown too
large) shakes the finger and swings the chamber pressure at a few hertz; the prescribed
motions have next to nothing there. Per channel (a finger's tracking error, a chamber's
pressure), every sample:

1. a causal second-order Butterworth high-pass at 1 Hz (one biquad, transposed direct
   form II, started at rest on the first sample so a constant level is no step). Second
   order, not higher: its step response crosses zero once, so a vent from 180 kPa is one
   half cycle, where a fourth-order filter rings on for a second;
2. its output and its square are summed over blocks of :data:`BLOCK_S`; the statistics
   below are *variances* (about the mean), because a ramp's curvature passes a high-pass
   as a slowly varying offset (a brisk passive cycle's pressure ramp: several kPa), which
   is no oscillation;
3. a Schmitt trigger at ± the threshold (clear of sensor noise and pressure ripple)
   counts the signal's half cycles, and notes when they fell, for the frequency.

At each block's end a channel *trips* when, over the last :data:`WINDOW_BLOCKS` blocks
(1.5 s), the RMS about the mean exceeds its threshold, *and* every block of the last
:data:`SUSTAIN_BLOCKS` (1 s) holds at least half the threshold (sustained, not one
burst: a vent or a pressure step rings the filter for well under a second), *and* the
Schmitt trigger saw at least :data:`MIN_HALF_CYCLES` half cycles, at 1 Hz or faster (an
oscillation, not a drift, nor a slow motion tracked late, which the filter lets through
in part: a quarter at 0.5 Hz). The frequency it reports is from the half cycles' times,
the amplitude is √2 · RMS (a sine's peak). Cost: O(1) per sample and channel, one
compiled call for all channels (``docs/performance.md``).
"""

from __future__ import annotations

import copy
import math

import numpy as np
from numba import njit
from scipy import signal

from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.metrics import OSCILLATION_CUTOFF_HZ
from pamcore.model import FloatArray

BLOCK_S = 0.25
"""One block: half a period at 2 Hz, where the limit cycles of the twin sit."""
WINDOW_BLOCKS = 6
"""1.5 s of blocks: the RMS window."""
SUSTAIN_BLOCKS = 4
"""The last 1 s of blocks must each hold half the threshold."""
MIN_HALF_CYCLES = 3
"""1.5 cycles within the window: at 1 Hz, 3 half cycles fit in 1.5 s."""

FILTER_ORDER = 2

# Columns of the per-channel state; the filter's two delays per section follow.
SCHMITT, PRIMED, BLOCK_SUM, BLOCK_SQUARES, BLOCK_HALVES, FIRST_HALF, LAST_HALF = range(7)
N_STATE = 7
# Rows of a block in the ring: mean, mean square, half cycles, first and last half cycle.
RING_MEAN, RING_MS, RING_HALVES, RING_FIRST, RING_LAST = range(5)


@njit(cache=True)
def _detector_step(
    coef: FloatArray,
    thresholds: FloatArray,
    state: FloatArray,
    delays: FloatArray,
    ring: FloatArray,
    counters: np.ndarray,
    x: FloatArray,
    block_len: int,
    max_half_period: float,
    tripped: np.ndarray,
    rms: FloatArray,
    half_period: FloatArray,
) -> bool:
    """One sample ``x`` of every channel; at a block's end, whether any channel trips.

    ``coef`` is ``(sections, 5)`` of ``(b0, b1, b2, a1, a2)``, ``delays`` ``(channels,
    sections, 2)``; ``counters`` is ``(sample, block index, blocks
    filled)``; ``max_half_period`` is half the cut-off's period in samples. A non-finite
    sample is skipped and restarts that channel's filter at rest on the next one.
    """
    k = counters[0]
    for c in range(x.shape[0]):
        s = state[c]
        v = x[c]
        if not math.isfinite(v):
            s[PRIMED] = 0.0  # no reading (or not watched now): restart at rest afterwards
            continue
        z = delays[c]
        if s[PRIMED] == 0.0:
            # Each section at rest for a constant input u (a high-pass: output 0).
            u = v
            for j in range(coef.shape[0]):
                b0, b1, b2, a1, a2 = coef[j]
                out = u * (b0 + b1 + b2) / (1.0 + a1 + a2)
                z[j, 1] = b2 * u - a2 * out
                z[j, 0] = b1 * u - a1 * out + z[j, 1]
                u = out
            s[PRIMED] = 1.0
        y = v
        for j in range(coef.shape[0]):
            b0, b1, b2, a1, a2 = coef[j]
            u = y
            y = b0 * u + z[j, 0]
            z[j, 0] = b1 * u - a1 * y + z[j, 1]
            z[j, 1] = b2 * u - a2 * y
        s[BLOCK_SUM] += y
        s[BLOCK_SQUARES] += y * y
        h = thresholds[c]
        if (s[SCHMITT] <= 0.0 and y > h) or (s[SCHMITT] >= 0.0 and y < -h):
            if s[SCHMITT] != 0.0:
                s[BLOCK_HALVES] += 1.0
                if s[BLOCK_HALVES] == 1.0:
                    s[FIRST_HALF] = k
                s[LAST_HALF] = k
            s[SCHMITT] = 1.0 if y > h else -1.0
    counters[0] = k + 1
    if (k + 1) % block_len != 0:
        return False
    n_blocks = ring.shape[1]
    slot = counters[1] % n_blocks
    for c in range(x.shape[0]):
        s = state[c]
        ring[RING_MEAN, slot, c] = s[BLOCK_SUM] / block_len
        ring[RING_MS, slot, c] = s[BLOCK_SQUARES] / block_len
        ring[RING_HALVES, slot, c] = s[BLOCK_HALVES]
        ring[RING_FIRST, slot, c] = s[FIRST_HALF]
        ring[RING_LAST, slot, c] = s[LAST_HALF]
        s[BLOCK_SUM] = 0.0
        s[BLOCK_SQUARES] = 0.0
        s[BLOCK_HALVES] = 0.0
    counters[1] += 1
    counters[2] = min(counters[2] + 1, n_blocks)
    any_trip = False
    for c in range(x.shape[0]):
        tripped[c] = False
        if counters[2] < n_blocks:
            continue
        total = 0.0
        mean = 0.0
        halves = 0.0
        first = math.inf
        last = -math.inf
        sustained = True
        quarter = 0.25 * thresholds[c] * thresholds[c]
        for j in range(n_blocks):
            age = (counters[1] - 1 - j) % n_blocks  # j = 0 is the newest block
            ms = ring[RING_MS, age, c]
            m = ring[RING_MEAN, age, c]
            total += ms
            mean += m
            n = ring[RING_HALVES, age, c]
            if n > 0.0:
                halves += n
                first = min(first, ring[RING_FIRST, age, c])
                last = max(last, ring[RING_LAST, age, c])
            if j < SUSTAIN_BLOCKS and ms - m * m < quarter:
                sustained = False
        mean /= n_blocks
        rms[c] = math.sqrt(max(total / n_blocks - mean * mean, 0.0))
        half_period[c] = (last - first) / (halves - 1.0) if halves > 1.0 else math.inf
        fast = half_period[c] <= max_half_period
        if rms[c] > thresholds[c] and sustained and halves >= MIN_HALF_CYCLES and fast:
            tripped[c] = True
            any_trip = True
    return any_trip


class OscillationDetector:
    """Sustained oscillation above 1 Hz on each of ``thresholds.size`` channels.

    Args:
        thresholds: RMS above 1 Hz that trips, per channel, in the channel's unit.
        period_s: the sampling period (the control period), s.
    """

    def __init__(self, thresholds: FloatArray, period_s: float) -> None:
        require_finite_in_range("period_s", period_s, 0.0, 0.1, low_inclusive=False)
        self.thresholds = np.ascontiguousarray(thresholds, dtype=np.float64)
        if (
            self.thresholds.ndim != 1
            or not np.all(np.isfinite(self.thresholds))
            or np.any(self.thresholds <= 0.0)
        ):
            raise ParameterError("thresholds", "must be positive and finite, one per channel")
        self.period_s = period_s
        sos = signal.butter(
            FILTER_ORDER, OSCILLATION_CUTOFF_HZ, btype="highpass", fs=1.0 / period_s, output="sos"
        )
        self._coef = np.ascontiguousarray(sos[:, [0, 1, 2, 4, 5]])
        self.block_len = max(round(BLOCK_S / period_s), 1)
        self._max_half_period = 0.5 / (OSCILLATION_CUTOFF_HZ * period_s)
        n = self.thresholds.size
        self._state = np.zeros((n, N_STATE))
        self._delays = np.zeros((n, self._coef.shape[0], 2))
        self._ring = np.zeros((5, WINDOW_BLOCKS, n))
        self._counters = np.zeros(3, dtype=np.int64)
        self.tripped = np.zeros(n, dtype=np.bool_)
        self.rms = np.zeros(n)
        self._half_period = np.full(n, math.inf)

    def reset(self) -> None:
        """Forget everything: the next sample starts the filters at rest."""
        self._state[:] = 0.0
        self._delays[:] = 0.0
        self._ring[:] = 0.0
        self._counters[:] = 0
        self.tripped[:] = False

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernel, on a copy: changes nothing.
        Otherwise the supervisor's first new frame compiles it, in the loop's first
        period: 1.3 s of it on a cold cache (a new install)."""
        copy.deepcopy(self).update(np.zeros(self.thresholds.size))

    def update(self, x: FloatArray) -> bool:
        """One sample of every channel; whether any channel trips now (see :attr:`tripped`)."""
        tripped = _detector_step(
            self._coef,
            self.thresholds,
            self._state,
            self._delays,
            self._ring,
            self._counters,
            x,
            self.block_len,
            self._max_half_period,
            self.tripped,
            self.rms,
            self._half_period,
        )
        return bool(tripped)

    def frequency_hz(self, channel: int) -> float:
        """The oscillation's frequency on ``channel`` from its last window's half cycles, Hz."""
        return 1.0 / (2.0 * float(self._half_period[channel]) * self.period_s)

    def amplitude(self, channel: int) -> float:
        """The oscillation's amplitude (± peak of a sine of that RMS) over the last window."""
        return math.sqrt(2.0) * float(self.rms[channel])

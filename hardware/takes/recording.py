"""Recording what a live source gives into a :class:`~hardware.takes.take.Take`."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from hardware.takes.live import AngleSource, Sample
from hardware.takes.take import DEFAULT_MAX_GAP_S, Take, TakeError, _angle_gaps
from pamcore.exceptions import ParameterError
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS


class TakeRecorder:
    """Collects live samples into a :class:`Take`.

    Feed it what a source gave (:meth:`add`, e.g. from the loop that also uses
    the samples) or let it pull (:meth:`pull_from`). Samples that do not come
    after the previous one in time are dropped and counted.
    """

    def __init__(self, source: str = "live", max_samples: int = 200 * 3600) -> None:
        if max_samples < 2:
            raise ParameterError("max_samples", "must be at least 2")
        self.source = source
        self.max_samples = max_samples
        self._t: list[float] = []
        self._a: list[FloatArray] = []
        self.dropped_out_of_order = 0
        self.dropped_full = 0

    def __len__(self) -> int:
        return len(self._t)

    def add(self, samples: Iterable[Sample]) -> int:
        """Append samples; returns how many were kept."""
        kept = 0
        for t, a in samples:
            arr = np.asarray(a, dtype=np.float64)
            if arr.shape != (N_FINGERS,) or not math.isfinite(t):
                raise ParameterError("samples", f"must be (time, ({N_FINGERS},) angles) pairs")
            if self._t and t <= self._t[-1]:
                self.dropped_out_of_order += 1
            elif len(self._t) >= self.max_samples:
                self.dropped_full += 1
            else:
                self._t.append(float(t))
                self._a.append(arr.copy())
                kept += 1
        return kept

    def pull_from(self, source: AngleSource) -> list[Sample]:
        """Pull from ``source``, keep a copy, and return what was pulled."""
        samples = source.pull()
        self.add(samples)
        return samples

    def take(self, max_gap_s: float = DEFAULT_MAX_GAP_S) -> Take:
        """The recording so far: times from the first sample; short NaN runs filled.

        Raises:
            TakeError: fewer than two samples.
        """
        if len(self._t) < 2:
            raise TakeError(f"{self.source}: {len(self._t)} samples recorded; a take needs 2.")
        t = np.asarray(self._t)
        a = np.vstack(self._a)
        step = np.diff(t)
        median = float(np.median(step))
        rate = 1.0 / median
        angles, bad, n_filled = _angle_gaps(a, rate, max_gap_s, what="read NaN")
        for i in np.flatnonzero(step > max(2.0 * median, max_gap_s)):
            bad.append(
                f"all fingers: no sample for {step[i]:.3f} s after "
                f"t = {t[i] - t[0]:.3f} s (the source stalled)"
            )
        if self.dropped_out_of_order:
            bad.append(
                f"all fingers: {self.dropped_out_of_order} samples arrived out of "
                f"order and were dropped"
            )
        if self.dropped_full:
            bad.append(
                f"all fingers: the recording stopped at {self.max_samples} samples; "
                f"{self.dropped_full} later ones were dropped"
            )
        notes = [
            f"filled {n_filled} NaN angles in gaps of at most {max_gap_s:g} s",
            f"median rate {rate:.4g} Hz",
        ]
        return Take(t - t[0], angles, rate, bad, self.source, notes)

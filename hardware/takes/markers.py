"""From the 16 markers of a take to its five angles: gaps filled, the markers' noise
estimated (and what it does to the angles), a noisy take smoothed, what is bad flagged
(``docs/mirror.md``). The C3D and the marker CSV readers both end here."""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter, filtfilt

from hardware.takes.take import Take, TakeError
from pamcore.mirror import (
    MarkerSet,
    bending_angles_from_points,
    fill_marker_gaps,
    stack_markers,
)
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS

MARKER_NOISE_WARN_MM = 0.5
"""Marker noise (RMS per axis) above which a take is flagged: on a hand's short
segments 0.5 mm already makes the bending angles noisy by about 2° RMS, and 1 mm by
3-5° (``docs/mirror.md``)."""

SMOOTH_CUTOFF_HZ = 6.0
"""A take whose markers are noisier than :data:`MARKER_NOISE_WARN_MM` has them smoothed
(zero-phase 2nd-order Butterworth at this cutoff, the usual choice for hand movement in
motion capture) before its angles are computed: on the test hand, 1 mm of marker noise
then leaves 1-1.7° RMS in the angles instead of 3-5° and no upward bias on the open hand
(``docs/mirror.md``)."""


def noise_rms(x: FloatArray) -> FloatArray:
    """The RMS of the white noise on ``x`` ``(n, ...)`` along axis 0, from its third
    differences: for noise of RMS σ they have RMS σ·√20, while a hand's smooth movement
    adds only its jerk × (frame period)³, far below a tenth of a millimetre (or of a
    degree) at capture rates. NaN where fewer than four consecutive frames are seen."""
    d3 = np.diff(np.asarray(x, dtype=np.float64), n=3, axis=0)
    seen = np.isfinite(d3)
    count = seen.sum(axis=0)
    total = np.where(seen, d3 * d3, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(np.where(count > 0, np.sqrt(total / np.maximum(count, 1) / 20.0), np.nan))


def _smooth_markers(stacked: FloatArray, rate_hz: float) -> FloatArray:
    """:data:`SMOOTH_CUTOFF_HZ` zero-phase low-pass of ``(n, 16, 3)`` markers, each
    stretch of frames where a marker is seen filtered on its own (gaps stay NaN)."""
    b, a = butter(2, SMOOTH_CUTOFF_HZ / (0.5 * rate_hz))
    out = stacked.copy()
    seen = np.all(np.isfinite(stacked), axis=2)  # (n, 16)
    for k in range(stacked.shape[1]):
        edges = np.diff(np.concatenate(([0], seen[:, k].astype(np.int8), [0])))
        for start, stop in zip(
            np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True
        ):
            if stop - start > 15:  # filtfilt's padding needs a few periods of the filter
                out[start:stop, k] = filtfilt(b, a, stacked[start:stop, k], axis=0)
    return out


def _noise_warning(
    marker_mm: dict[str, float], angle_rad: dict[str, float], smoothed: bool
) -> str | None:
    noisy = {m: v for m, v in marker_mm.items() if v > MARKER_NOISE_WARN_MM}
    if not noisy:
        return None
    worst = max(noisy, key=lambda m: noisy[m])
    finger = max(angle_rad, key=lambda f: angle_rad[f]) if angle_rad else None
    implied = (
        f"; the angles are noisy by up to {math.degrees(angle_rad[finger]):.1f}° RMS ({finger})"
        if finger is not None
        else ""
    )
    done = (
        f"the markers were smoothed at {SMOOTH_CUTOFF_HZ:g} Hz before the angles were "
        "computed, which removes most of it; check the take's preview, or record it again"
        if smoothed
        else "smooth the take in the capture software or record it again"
    )
    return (
        f"marker noise above {MARKER_NOISE_WARN_MM:g} mm RMS on {len(noisy)} of "
        f"{len(marker_mm)} markers, up to {noisy[worst]:.2f} mm ({worst}){implied}: {done}"
    )


def _take_from_markers(
    points: FloatArray,
    rate_hz: float,
    marker_set: MarkerSet,
    max_gap_s: float,
    where: str,
    notes: list[str],
    mm_per_unit: float = 1.0,
) -> Take:
    """Gap-fill ``(n, 16, 3)`` markers, compute the angles, estimate the markers' noise
    (and what it does to the angles), and flag what is bad."""
    markers = {name: points[:, k, :] for k, name in enumerate(marker_set.names)}
    filled, report = fill_marker_gaps(markers, marker_set, rate_hz, max_gap_s)
    stacked = stack_markers(filled, marker_set)
    angles = bending_angles_from_points(stacked)
    per_axis = noise_rms(points) * mm_per_unit  # (16, 3), the raw (unfilled) markers
    marker_mm = {
        m: round(float(np.sqrt(np.nanmean(per_axis[k] ** 2))), 4)
        for k, m in enumerate(marker_set.names)
        if np.any(np.isfinite(per_axis[k]))
    }
    finger_rad = {
        f: round(float(v), 5)
        for f, v in zip(FINGERS, noise_rms(angles), strict=True)
        if math.isfinite(v)
    }
    noisy = any(v > MARKER_NOISE_WARN_MM for v in marker_mm.values())
    smoothed = noisy and rate_hz > 4.0 * SMOOTH_CUTOFF_HZ
    if smoothed:
        angles = bending_angles_from_points(_smooth_markers(stacked, rate_hz))
    if np.all(np.isnan(angles)):
        never = [
            m for m in marker_set.names if np.all(np.isnan(points[:, marker_set.names.index(m)]))
        ]
        why = f" ({', '.join(never)} never seen)" if never else ""
        raise TakeError(f"{where}: no finger angle can be computed in any frame{why}.")
    n = points.shape[0]
    notes = [report.summary(), *report.filled_notes(), *notes]
    if marker_mm:
        worst = max(marker_mm, key=lambda m: marker_mm[m])
        notes.append(f"marker noise at most {marker_mm[worst]:.2f} mm RMS ({worst})")
    bad = report.problems()
    warning = _noise_warning(marker_mm, finger_rad, smoothed)
    if warning is not None:
        bad.append(warning)
    return Take(np.arange(n) / rate_hz, angles, rate_hz, bad, where, notes, marker_mm, finger_rad)

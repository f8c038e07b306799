"""A recorded take of the healthy hand (:class:`Take`), the error every take reader
raises (:class:`TakeError`), and what the readers share: reading a file within a size
limit, and filling short gaps in the angles."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pamcore.exceptions import ParameterError
from pamcore.mirror import (
    Gap,
    fill_gaps,
)
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS

MAX_TAKE_BYTES = 50_000_000
"""Largest take file read (50 MB); a 10-minute 200 Hz C3D of 16 markers is about 31 MB."""


DEFAULT_MAX_GAP_S = 0.1
"""Occlusions up to this long are interpolated; longer ones stay NaN and are flagged."""


class TakeError(ValueError):
    """A take cannot be read. The message is one sentence naming what and where."""


@dataclass(frozen=True, eq=False)
class Take:
    """A recording of the healthy hand: five bending angles over time.

    Attributes:
        t_s: ``(n,)`` seconds from the first frame (which is at 0), increasing.
        angles_rad: ``(n, 5)`` bending angles, ``FINGERS`` order; NaN where a
            gap was too long to fill (see ``bad``).
        rate_hz: frame rate of the recording (nominal; live takes: the median).
        bad: one human-readable sentence per problem left in the data, e.g.
            ``"index: INDEX_PIP occluded at frames 120-180 (...), left as gap"``.
        source: where it came from (file name, stream name).
        notes: what was done to it that is not a problem (gaps filled, units).
        marker_noise_mm: per marker, its estimated noise
            (:func:`~hardware.takes.markers.noise_rms`), mm; empty for an angle take.
        angle_noise_rad: per finger, the noise those markers put into its angle (before
            the smoothing a noisy take gets,
            :data:`~hardware.takes.markers.SMOOTH_CUTOFF_HZ`).
    """

    t_s: FloatArray
    angles_rad: FloatArray
    rate_hz: float
    bad: list[str]
    source: str
    notes: list[str] = field(default_factory=list)
    marker_noise_mm: dict[str, float] = field(default_factory=dict)
    angle_noise_rad: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.array(self.t_s, dtype=np.float64)
        a = np.array(self.angles_rad, dtype=np.float64)
        if t.ndim != 1 or a.shape != (t.shape[0], N_FINGERS):
            raise ParameterError("angles_rad", f"must be (n, {N_FINGERS}) with n = len(t_s)")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise ParameterError("t_s", "must be finite and strictly increasing")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ParameterError("rate_hz", f"must be > 0 Hz, got {self.rate_hz!r}")
        t.setflags(write=False)
        a.setflags(write=False)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "angles_rad", a)

    @property
    def n_frames(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if self.n_frames else 0.0


def _read_bytes(source: str | Path | bytes, max_bytes: int, name: str | None) -> tuple[bytes, str]:
    if isinstance(source, bytes | bytearray | memoryview):
        where = name or "the uploaded file"
        data = bytes(source)
        if len(data) > max_bytes:
            raise TakeError(
                f"{where} is {len(data) / 1e6:.1f} MB; the limit is {max_bytes / 1e6:g} MB."
            )
        return data, where
    path = Path(source)
    where = name or path.name
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise TakeError(f"{where} is {size / 1e6:.1f} MB; the limit is {max_bytes / 1e6:g} MB.")
        with path.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise TakeError(f"{where} cannot be read: {exc.strerror or exc}.") from None
    if len(data) > max_bytes:
        raise TakeError(f"{where} grew past {max_bytes / 1e6:g} MB while being read.")
    return data, where


def _angle_gaps(
    angles: FloatArray, rate_hz: float, max_gap_s: float, what: str = "missing"
) -> tuple[FloatArray, list[str], int]:
    """Fill each finger's short NaN runs; sentences for the long ones; count filled."""
    out = angles.copy()
    bad: list[str] = []
    n_filled = 0
    n = angles.shape[0]
    for i, finger in enumerate(FINGERS):
        before = int(np.isnan(angles[:, i]).sum())
        if before == 0:
            continue
        col, left = fill_gaps(angles[:, i], rate_hz, max_gap_s)
        out[:, i] = col
        n_filled += before - sum(g.frames for g in left)
        bad += [_gap_sentence(finger, g, rate_hz, n, what) for g in left]
    return out, bad, n_filled


def _gap_sentence(finger: str, g: Gap, rate_hz: float, n: int, what: str) -> str:
    if g.frames == n:
        return f"{finger}: no angle in any of the {n} frames"
    t0, t1 = g.start_frame / rate_hz, g.end_frame / rate_hz
    edge = ", at the edge of the take" if g.start_frame == 0 or g.end_frame == n - 1 else ""
    return (
        f"{finger}: frames {g.start_frame}-{g.end_frame} {what} ({t0:.3f}-{t1:.3f} s, "
        f"{g.duration_s(rate_hz):.3f} s){edge}, left as gap"
    )

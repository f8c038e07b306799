"""Compact storage of control-loop samples: quantised, delta-coded, compressed columns.

A chunk holds up to a few seconds of samples. Each channel is quantised to its
sensor's resolution (0.001 rad for angles, 0.1 kPa for pressures, 1 µs for
time), delta-coded along time (slow signals give small integers), and the
columns are zlib-compressed together. Missing readings (NaN, a dropped-out
sensor) are kept in a validity bitmap, so they come back as NaN. A last bitmap
says, per sample, whether the glove was tracking (``LoopSample.tracking``):
statistics count only those samples.

Decoding returns each value within half its resolution of what was recorded.
A row per sample and finger costs about eight times more disk (``docs/performance.md``).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

MAGIC = b"PDS2"
MAGIC_V1 = b"PDS1"
"""Chunks from before the tracking bitmap (until migration 0006); still read."""
TIME_RESOLUTION_S = 1e-6

CHANNELS: tuple[tuple[str, float], ...] = (
    ("desired_rad", 0.001),
    ("measured_rad", 0.001),
    ("command_a_kpa", 0.1),
    ("command_b_kpa", 0.1),
    ("pressure_a_kpa", 0.1),
    ("pressure_b_kpa", 0.1),
)
"""Channel name and resolution; each channel is ``(n, 5)``, one column per finger."""

_HEADER = struct.Struct("<4sIId")  # magic, samples, channels, first time (s)


class CodecError(ValueError):
    """A chunk is corrupt or from an unknown format."""


@dataclass(frozen=True)
class SampleBlock:
    """Samples of one chunk: times ``(n,)`` s and each channel ``(n, 5)``."""

    t_s: FloatArray
    channels: dict[str, FloatArray]
    commanded: npt.NDArray[np.bool_] | None = None
    """``(n,)``: the glove was tracking (see :attr:`tracked`); ``None``: every sample."""

    def __post_init__(self) -> None:
        n = self.t_s.shape[0]
        for name, _ in CHANNELS:
            if self.channels[name].shape != (n, N_FINGERS):
                raise ValueError(f"channel {name} must be ({n}, {N_FINGERS})")
        if self.commanded is not None and self.commanded.shape != (n,):
            raise ValueError(f"commanded must be ({n},)")

    @property
    def tracked(self) -> npt.NDArray[np.bool_]:
        """``(n,)``: the samples where the supervisor sent the controller's command."""
        if self.commanded is None:
            return np.ones(self.t_s.shape[0], dtype=bool)
        return self.commanded


def join_blocks(blocks: Sequence[SampleBlock]) -> SampleBlock:
    """Consecutive blocks as one (no samples: an empty block)."""
    if not blocks:
        empty = np.zeros((0, N_FINGERS))
        return SampleBlock(np.zeros(0), {name: empty for name, _ in CHANNELS})
    return SampleBlock(
        np.concatenate([b.t_s for b in blocks]),
        {name: np.concatenate([b.channels[name] for b in blocks]) for name, _ in CHANNELS},
        np.concatenate([b.tracked for b in blocks]),
    )


def commanded_from_pressures(channels: dict[str, FloatArray]) -> npt.NDArray[np.bool_]:
    """For chunks stored before the tracking bitmap: a sample was tracking when some
    chamber was commanded above zero. Paused, faulted and vented periods command zero
    everywhere; a tracking period almost never does (the controllers keep the
    antagonist pressurised), and one that did would have an error near zero anyway."""
    a = np.nan_to_num(channels["command_a_kpa"])
    b = np.nan_to_num(channels["command_b_kpa"])
    return np.asarray(np.any((a > 0.0) | (b > 0.0), axis=1))


def _delta(values: FloatArray, resolution: float) -> tuple[bytes, bytes]:
    """Quantised deltas (int32) and validity bitmap of one channel, column-major."""
    valid = np.isfinite(values)
    filled = np.where(valid, values, 0.0)
    # Hold the last valid value over gaps, so a dropout costs no large deltas.
    idx = np.where(valid, np.arange(values.shape[0])[:, None], 0)
    np.maximum.accumulate(idx, axis=0, out=idx)
    filled = np.take_along_axis(filled, idx, axis=0)
    q = np.rint(filled / resolution).astype(np.int64)
    d = np.diff(q, axis=0, prepend=np.zeros((1, q.shape[1]), dtype=np.int64))
    if np.any(np.abs(d) > np.iinfo(np.int32).max):
        raise CodecError("a value is too large for its channel's resolution")
    return d.astype("<i4").tobytes(order="F"), np.packbits(valid, axis=None).tobytes()


def encode(block: SampleBlock) -> bytes:
    """One chunk's bytes."""
    n = block.t_s.shape[0]
    t0 = float(block.t_s[0]) if n else 0.0
    parts = [_HEADER.pack(MAGIC, n, len(CHANNELS), t0)]
    t_d, _ = _delta((block.t_s - t0)[:, None], TIME_RESOLUTION_S)
    body = [t_d]
    for name, resolution in CHANNELS:
        deltas, valid = _delta(np.asarray(block.channels[name], dtype=np.float64), resolution)
        body += [deltas, valid]
    body.append(np.packbits(block.tracked).tobytes())
    parts.append(zlib.compress(b"".join(body), 6))
    return b"".join(parts)


def decode(payload: bytes) -> SampleBlock:
    """A chunk back from its bytes.

    Raises:
        CodecError: if the bytes are not a whole chunk of this format.
    """
    try:
        magic, n, n_channels, t0 = _HEADER.unpack_from(payload)
    except struct.error:
        raise CodecError("chunk shorter than its header") from None
    if magic not in (MAGIC, MAGIC_V1) or n_channels != len(CHANNELS):
        raise CodecError("not a pamdash sample chunk of this version")
    try:
        body = zlib.decompress(payload[_HEADER.size :])
    except zlib.error as exc:
        raise CodecError(f"chunk body does not decompress: {exc}") from None
    width = 4 * n
    mask_bytes = (n * N_FINGERS + 7) // 8
    tracked_bytes = (n + 7) // 8 if magic == MAGIC else 0
    expected = width + len(CHANNELS) * (width * N_FINGERS + mask_bytes) + tracked_bytes
    if len(body) != expected:
        raise CodecError(f"chunk body is {len(body)} bytes, expected {expected}")

    def column(data: bytes, cols: int, resolution: float) -> FloatArray:
        d = np.frombuffer(data, dtype="<i4").reshape((n, cols), order="F").astype(np.int64)
        return np.asarray(np.cumsum(d, axis=0) * resolution, dtype=np.float64)

    t = t0 + column(body[:width], 1, TIME_RESOLUTION_S)[:, 0]
    pos = width
    channels: dict[str, FloatArray] = {}
    for name, resolution in CHANNELS:
        values = column(body[pos : pos + width * N_FINGERS], N_FINGERS, resolution)
        pos += width * N_FINGERS
        bits = np.unpackbits(np.frombuffer(body[pos : pos + mask_bytes], dtype=np.uint8))
        pos += mask_bytes
        valid = bits[: n * N_FINGERS].reshape((n, N_FINGERS)).astype(bool)
        channels[name] = np.where(valid, values, np.nan)
    if magic == MAGIC_V1:
        return SampleBlock(t, channels, commanded_from_pressures(channels))
    bits = np.unpackbits(np.frombuffer(body[pos : pos + tracked_bytes], dtype=np.uint8))
    return SampleBlock(t, channels, bits[:n].astype(bool))

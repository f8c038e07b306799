"""Where the healthy hand's finger angles come from, for mirror mode (``docs/mirror.md``).

Recorded takes (:class:`Take`):

* :func:`read_c3d`: a motion-capture take (C3D, read with ezc3d), markers as in
  :data:`~pamcore.mirror.PAPER_MARKERS` or a lab's own :class:`~pamcore.mirror.MarkerSet`;
* :func:`read_marker_csv`: the same markers as a CSV table;
* :func:`read_angle_csv`: five bending angles as a CSV table (a recorded take).

Live sources (:class:`AngleSource`: ``pull()`` and ``close()``):

* :class:`LslAngleSource`: a Lab Streaming Layer stream of five angles or of
  the 16 markers, timestamps on ``time.perf_counter()``'s clock;
* :class:`GloveAngleSource`: a second glove worn on the healthy hand, read
  only (it never commands a valve);
* :class:`TakeRecorder` turns what a live source gave into a :class:`Take`.

Every file error is a :class:`TakeError` whose message is one sentence naming
what is wrong and where (marker, line, frame). ezc3d reads a C3D file only
after :func:`check_c3d` has validated its header and parameter section in
Python, because ezc3d crashes the process (segmentation fault, abort) or hangs
on some corrupt files.
"""

from __future__ import annotations

import csv
import io
import math
import struct
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
from scipy.signal import butter, filtfilt

from hardware.driver import GloveDriver
from hardware.errors import HardwareError
from pamcore.exceptions import ParameterError
from pamcore.mirror import (
    MARKERS_PER_HAND,
    PAPER_MARKERS,
    Gap,
    MarkerSet,
    bending_angles_from_points,
    fill_gaps,
    fill_marker_gaps,
    stack_markers,
)
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS

MAX_TAKE_BYTES = 50_000_000
"""Largest take file read (50 MB); a 10-minute 200 Hz C3D of 16 markers is about 31 MB."""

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

MM_PER_UNIT = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
"""POINT:UNITS a take may give its markers in; anything else is taken as mm, and said."""

DEFAULT_MAX_GAP_S = 0.1
"""Occlusions up to this long are interpolated; longer ones stay NaN and are flagged."""

ANGLE_COLUMNS: tuple[str, ...] = tuple(f"{f}_rad" for f in FINGERS)
"""Columns of an angle CSV after the time column: ``thumb_rad`` ... ``little_rad``."""

LSL_ANGLE_CHANNELS = N_FINGERS
LSL_MARKER_CHANNELS = 3 * MARKERS_PER_HAND

Sample = tuple[float, FloatArray]
"""``(timestamp_s, angles_rad (5,))``: timestamp on ``time.perf_counter()``'s clock."""


class TakeError(ValueError):
    """A take cannot be read. The message is one sentence naming what and where."""


class SourceError(HardwareError):
    """A live angle source cannot be used: not found, the wrong layout, or lost."""


# -- the take -----------------------------------------------------------------------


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
        marker_noise_mm: per marker, its estimated noise (:func:`noise_rms`), mm;
            empty for an angle take.
        angle_noise_rad: per finger, the noise those markers put into its angle (before
            the smoothing a noisy take gets, :data:`SMOOTH_CUTOFF_HZ`).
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


# -- C3D -----------------------------------------------------------------------------

_BLOCK = 512
_PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS"}
_PARAM_TYPES = {-1: 1, 1: 1, 2: 2, 4: 4}  # C3D type code -> bytes per element
_MAX_PARAMETERS = 20_000


@dataclass(frozen=True)
class _Param:
    group: str
    name: str
    type: int
    dims: tuple[int, ...]
    offset: int  # of the first data byte in the file


@dataclass(frozen=True)
class C3dLayout:
    """What :func:`check_c3d` found in a C3D file's header and parameters."""

    processor: str
    n_points: int
    n_frames: int
    rate_hz: float
    float_data: bool
    labels: tuple[str, ...]
    units: str | None


class _Reader:
    """Numbers from a C3D file in its processor's byte order and float format."""

    def __init__(self, data: bytes, processor: int) -> None:
        self.data = data
        self.processor = processor
        self.order = ">" if processor == 86 else "<"

    def u8(self, at: int) -> int:
        return self.data[at]

    def i8(self, at: int) -> int:
        return struct.unpack_from("b", self.data, at)[0]  # type: ignore[no-any-return]

    def i16(self, at: int) -> int:
        return struct.unpack_from(self.order + "h", self.data, at)[0]  # type: ignore[no-any-return]

    def u16(self, at: int) -> int:
        return struct.unpack_from(self.order + "H", self.data, at)[0]  # type: ignore[no-any-return]

    def f32(self, at: int) -> float:
        if self.processor == 85:
            # DEC (VAX F) float: the IEEE bits with 16-bit words swapped, 4 times too large.
            b = self.data[at : at + 4]
            return float(struct.unpack("<f", b[2:4] + b[0:2])[0]) / 4.0
        return float(struct.unpack_from(self.order + "f", self.data, at)[0])


def _walk_parameters(r: _Reader, start: int, end: int, where: str) -> dict[tuple[str, str], _Param]:
    """Every parameter of the section ``[start, end)``, keyed by (GROUP, NAME)."""

    def corrupt(at: int, what: str) -> TakeError:
        return TakeError(f"{where}: the parameter section is corrupt at byte {at}: {what}.")

    groups: dict[int, str] = {}
    raw: list[tuple[int, str, int, tuple[int, ...], int, int]] = []
    i = start + 4
    for _ in range(_MAX_PARAMETERS):
        if i + 2 > end:
            raise corrupt(i, "an entry runs past the end of the section")
        n_chars = abs(r.i8(i))
        if n_chars == 0:
            break
        gid = r.i8(i + 1)
        if gid == 0:
            raise corrupt(i, "an entry has group number 0")
        name_end = i + 2 + n_chars
        if name_end + 2 > end:
            raise corrupt(i, "a name runs past the end of the section")
        name_bytes = r.data[i + 2 : name_end]
        # Printable ASCII, spaces included: Qualisys QTM names parameters
        # "Uncropped Measurement Length", and ezc3d reads them.
        if not all(0x20 <= b <= 0x7E for b in name_bytes) or not name_bytes.strip():
            raise corrupt(i, f"a name is not printable ASCII ({name_bytes!r})")
        name = name_bytes.decode("ascii").upper()
        step = r.i16(name_end)
        if step < 0 or (step != 0 and step < 2):
            raise corrupt(name_end, f"the offset to the next entry is {step}")
        nxt = name_end + step if step else end
        if nxt > end:
            raise corrupt(name_end, "the next entry would start past the end of the section")
        body = name_end + 2
        if gid < 0:
            if -gid in groups:
                raise corrupt(i, f"group number {-gid} is defined twice")
            if body + 1 > nxt or body + 1 + r.u8(body) > nxt:
                raise corrupt(i, f"group {name}'s description overruns its entry")
            groups[-gid] = name
        else:
            if body + 2 > nxt:
                raise corrupt(i, f"parameter {name} is cut short")
            ptype, ndims = r.i8(body), r.u8(body + 1)
            if ptype not in _PARAM_TYPES:
                raise corrupt(body, f"parameter {name} has data type {ptype}")
            if ndims > 7 or body + 2 + ndims > nxt:
                raise corrupt(body, f"parameter {name} has {ndims} dimensions")
            dims = tuple(r.data[body + 2 : body + 2 + ndims])
            size = math.prod(dims) * _PARAM_TYPES[ptype]
            data_at = body + 2 + ndims
            if data_at + size + 1 > nxt or data_at + size + 1 + r.u8(data_at + size) > nxt:
                raise corrupt(body, f"parameter {name}'s data overruns its entry")
            raw.append((gid, name, ptype, dims, data_at, i))
        if step == 0:
            break
        i = nxt
    else:
        raise corrupt(i, f"more than {_MAX_PARAMETERS} entries")
    if len(set(groups.values())) != len(groups):
        raise corrupt(start, "a group name is defined twice")
    params: dict[tuple[str, str], _Param] = {}
    for gid, name, ptype, dims, data_at, at in raw:
        if gid not in groups:
            raise corrupt(at, f"parameter {name} belongs to group {gid}, which is not defined")
        key = (groups[gid], name)
        if key in params:
            raise corrupt(at, f"parameter {key[0]}:{name} is defined twice")
        params[key] = _Param(groups[gid], name, ptype, dims, data_at)
    return params


def _values(r: _Reader, p: _Param) -> list[float]:
    """A numeric parameter's values (flattened)."""
    n = math.prod(p.dims)
    if p.type == 4:
        return [r.f32(p.offset + 4 * k) for k in range(n)]
    if p.type == 2:
        return [float(r.i16(p.offset + 2 * k)) for k in range(n)]
    return [float(r.i8(p.offset + k)) for k in range(n)]


def _strings(r: _Reader, p: _Param) -> list[str]:
    if p.type != -1:
        return []
    if not p.dims:
        return [r.data[p.offset : p.offset + 1].decode("latin-1").strip()]
    width, count = p.dims[0], math.prod(p.dims[1:])
    blob = r.data[p.offset : p.offset + width * count]
    return [blob[k * width : (k + 1) * width].decode("latin-1").strip() for k in range(count)]


def check_c3d(data: bytes, where: str = "the file") -> C3dLayout:
    """Validate a C3D file's header and parameter section, without ezc3d.

    Checks the header key (byte 1 is 0x50) and parameter pointer (byte 0), the
    processor type, every parameter entry (names, types, sizes within the
    section), the POINT group (USED, RATE, LABELS, matching the header), the
    analog channel count, and that the data section is as long as the frames
    the header announces.

    Raises:
        TakeError: one sentence naming what is wrong and where.
    """
    size = len(data)
    if size == 0:
        raise TakeError(f"{where} is empty (0 bytes).")
    if size < _BLOCK:
        raise TakeError(f"{where} is {size} bytes long, shorter than a C3D header (512 bytes).")
    if data[1] != 0x50:
        raise TakeError(
            f"{where} is not a C3D file: byte 1 is 0x{data[1]:02x}, where a C3D file has 0x50."
        )
    pblock = data[0]
    if pblock < 2:
        raise TakeError(
            f"{where} is not a C3D file: its parameter section pointer (byte 0) is {pblock}."
        )
    pstart = (pblock - 1) * _BLOCK
    if pstart + 4 > size:
        raise TakeError(f"{where} is truncated: its parameter section (block {pblock}) is missing.")
    proc = data[pstart + 3]
    if proc not in _PROCESSORS:
        raise TakeError(
            f"{where} is corrupt: processor type {proc} at byte {pstart + 3} (expected 84-86)."
        )
    n_blocks = data[pstart + 2]
    pend = pstart + n_blocks * _BLOCK
    if n_blocks == 0:
        raise TakeError(f"{where} is corrupt: its parameter section has 0 blocks.")
    if pend > size:
        raise TakeError(f"{where} is truncated inside its parameter section ({size} bytes).")
    r = _Reader(data, proc)
    params = _walk_parameters(r, pstart, pend, where)

    def param(group: str, name: str) -> _Param | None:
        return params.get((group, name))

    n_points = r.u16(2)
    analog_per_frame = r.u16(4)
    first, last = r.u16(6), r.u16(8)
    scale = r.f32(12)
    data_block = r.u16(16)
    analog_samples = r.u16(18)
    header_rate = r.f32(20)
    if not math.isfinite(scale) or scale == 0.0:
        raise TakeError(f"{where} is corrupt: the header's point scale factor is {scale!r}.")
    used = param("POINT", "USED")
    if used is None:
        raise TakeError(f"{where} has no POINT:USED parameter (the number of markers).")
    used_v = _values(r, used)
    if not used_v or int(used_v[0]) % 65536 != n_points:
        raise TakeError(
            f"{where} is corrupt: the header has {n_points} markers, POINT:USED says {used_v[:1]}."
        )
    if n_points == 0:
        raise TakeError(f"{where} contains no markers (POINT:USED is 0).")
    rate_p = param("POINT", "RATE")
    rates = [("the header", header_rate)]
    if rate_p is not None and math.prod(rate_p.dims) >= 1 and rate_p.type == 4:
        rates.append(("POINT:RATE", _values(r, rate_p)[0]))
    for label, rate in rates:
        if not math.isfinite(rate) or rate <= 0.0:
            raise TakeError(f"{where} has no usable frame rate: {label} gives {rate:g} Hz.")
    rate_hz = rates[-1][1]
    if abs(rates[0][1] - rate_hz) > 1e-3 * rate_hz:
        raise TakeError(f"{where} is inconsistent: the header gives {rates[0][1]:g} Hz, "
                        f"POINT:RATE {rate_hz:g} Hz.")  # fmt: skip
    labels: list[str] = []
    for k in range(1, 100):
        p = param("POINT", "LABELS" if k == 1 else f"LABELS{k}")
        if p is None:
            break
        labels += _strings(r, p)
    if len(labels) < n_points:
        raise TakeError(f"{where} names {len(labels)} markers in POINT:LABELS "
                        f"but holds {n_points}.")  # fmt: skip
    units_p = param("POINT", "UNITS")
    units = _strings(r, units_p)[0] if units_p is not None and _strings(r, units_p) else None
    analog_used = param("ANALOG", "USED")
    if analog_used is not None and analog_samples > 0:
        channels = int(_values(r, analog_used)[0]) if math.prod(analog_used.dims) else 0
        if channels * analog_samples != analog_per_frame:
            raise TakeError(f"{where} is corrupt: {channels} analog channels × {analog_samples} "
                            f"samples per frame ≠ {analog_per_frame} in the header.")  # fmt: skip
    _check_rotations(r, param, size, where)
    n_frames = last - first + 1
    start_p, end_p = param("TRIAL", "ACTUAL_START_FIELD"), param("TRIAL", "ACTUAL_END_FIELD")
    if last == 65535 and start_p is not None and end_p is not None:
        # Over 65535 frames: the header cannot count them; TRIAL holds two 16-bit words each.
        s, e = (_values(r, p) for p in (start_p, end_p))
        if len(s) >= 2 and len(e) >= 2:
            n_frames = (int(e[0]) % 65536 + 65536 * (int(e[1]) % 65536)) - (
                int(s[0]) % 65536 + 65536 * (int(s[1]) % 65536)
            ) + 1  # fmt: skip
    if n_frames <= 0:
        raise TakeError(f"{where} has no frames (first frame {first}, last frame {last}).")
    if data_block < pblock + n_blocks:
        raise TakeError(f"{where} is corrupt: its data section (block {data_block}) starts "
                        f"inside the parameter section.")  # fmt: skip
    word = 4 if scale < 0 else 2
    frame_bytes = (4 * n_points + analog_per_frame) * word
    data_start = (data_block - 1) * _BLOCK
    whole = max((size - data_start) // frame_bytes, 0)
    if whole < n_frames:
        raise TakeError(f"{where} is truncated: it holds {whole} of its {n_frames} frames "
                        f"(data ends in frame {whole + 1}).")  # fmt: skip
    return C3dLayout(_PROCESSORS[proc], n_points, n_frames, rate_hz, scale < 0,
                     tuple(labels[:n_points]), units)  # fmt: skip


def _check_rotations(r: _Reader, param: Any, size: int, where: str) -> None:
    """The ROTATION group (ezc3d 1.7.2 hangs on a negative ROTATION:RATIO)."""
    limits = {"RATIO": 100, "USED": 1000}
    for name, high in limits.items():
        p = param("ROTATION", name)
        if p is None or p.type == -1 or not math.prod(p.dims):
            continue
        value = _values(r, p)[0]
        if not (math.isfinite(value) and 0 <= value <= high):
            raise TakeError(f"{where} is corrupt: ROTATION:{name} is {value:g} "
                            f"(allowed 0-{high}).")  # fmt: skip
    used, start = param("ROTATION", "USED"), param("ROTATION", "DATA_START")
    if used is not None and start is not None and used.type != -1 and math.prod(used.dims):
        block = _values(r, start)[0] if start.type != -1 and math.prod(start.dims) else 0
        if _values(r, used)[0] > 0 and not 1 <= block <= size // _BLOCK:
            raise TakeError(f"{where} is corrupt: ROTATION:DATA_START is block {block:g}, "
                            f"outside the file.")  # fmt: skip


def _read_bytes(source: str | Path | bytes, max_bytes: int, name: str | None) -> tuple[bytes, str]:
    if isinstance(source, bytes | bytearray | memoryview):
        where = name or "the uploaded file"
        data = bytes(source)
        if len(data) > max_bytes:
            raise TakeError(f"{where} is {len(data) / 1e6:.1f} MB; the limit is "
                            f"{max_bytes / 1e6:g} MB.")  # fmt: skip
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


def _match_labels(labels: Sequence[str], marker_set: MarkerSet, where: str) -> list[int]:
    """Index of each marker of ``marker_set`` in ``labels``.

    A label matches a marker exactly or, failing that, after a ``Subject:``
    prefix (Vicon writes ``"Anna:INDEX_PIP"``).
    """
    exact: dict[str, int] = {}
    suffix: dict[str, list[int]] = {}
    for k, label in enumerate(labels):
        if label in exact:
            raise TakeError(f"{where} has marker {label!r} twice (points {exact[label] + 1} "
                            f"and {k + 1}).")  # fmt: skip
        exact[label] = k
        suffix.setdefault(label.rsplit(":", 1)[-1], []).append(k)
    out: list[int] = []
    missing: list[str] = []
    for marker in marker_set.names:
        if marker in exact:
            out.append(exact[marker])
        elif len(suffix.get(marker, [])) == 1:
            out.append(suffix[marker][0])
        elif len(suffix.get(marker, [])) > 1:
            raise TakeError(f"{where} has marker {marker} under several subjects: "
                            f"{', '.join(labels[k] for k in suffix[marker])}.")  # fmt: skip
        else:
            missing.append(marker)
    if missing:
        shown = ", ".join(labels[:8]) + (", ..." if len(labels) > 8 else "")
        raise TakeError(f"{where} lacks marker(s) {', '.join(missing)} "
                        f"(it has {shown or 'none'}).")  # fmt: skip
    return out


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
        for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1),
                               strict=True):  # fmt: skip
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
        f: round(float(v), 5) for f, v in zip(FINGERS, noise_rms(angles), strict=True)
        if math.isfinite(v)
    }  # fmt: skip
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


def read_c3d(
    source: str | Path | bytes,
    marker_set: MarkerSet = PAPER_MARKERS,
    *,
    max_bytes: int = MAX_TAKE_BYTES,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    name: str | None = None,
) -> Take:
    """A motion-capture take from a C3D file: the healthy hand's five bending angles.

    The file is validated (:func:`check_c3d`) before ezc3d reads it. Marker
    names come from POINT:LABELS (a ``Subject:`` prefix is allowed); points
    with a negative residual or NaN are occluded. Gaps up to ``max_gap_s`` are
    interpolated; longer ones stay NaN and are listed in :attr:`Take.bad`.
    POINT:UNITS is read and noted (angles do not depend on it).

    Args:
        source: a path, or the file's bytes (an upload).
        marker_set: the lab's marker names.
        max_bytes: larger files are refused.
        max_gap_s: longest occlusion interpolated, s.
        name: how to call the file in messages (default: its file name).

    Raises:
        TakeError: one sentence: empty, not C3D, corrupt, truncated, too large,
            no frame rate, markers missing or ambiguous, nothing measurable.
    """
    data, where = _read_bytes(source, max_bytes, name)
    layout = check_c3d(data, where)
    _match_labels(layout.labels, marker_set, where)  # fail early, before ezc3d
    import ezc3d  # type: ignore[import-untyped]  # noqa: PLC0415  (70 ms; only C3D needs it)

    with tempfile.TemporaryDirectory(prefix="pamdash-c3d-") as tmp:
        path = Path(tmp) / "take.c3d"
        path.write_bytes(data)
        try:
            c3d = ezc3d.c3d(str(path))
            points = np.asarray(c3d["data"]["points"], dtype=np.float64)
            residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=np.float64)
            labels = [str(s).strip() for s in c3d["parameters"]["POINT"]["LABELS"]["value"]]
            k = 2
            while f"LABELS{k}" in c3d["parameters"]["POINT"]:
                labels += [
                    str(s).strip() for s in c3d["parameters"]["POINT"][f"LABELS{k}"]["value"]
                ]
                k += 1
            rate_hz = float(c3d["header"]["points"]["frame_rate"])
        except Exception as exc:  # ezc3d raises RuntimeError, OSError, IndexError, ...
            first_line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise TakeError(f"{where} cannot be read by ezc3d: {first_line}.") from None
    n_frames = points.shape[2] if points.ndim == 3 else 0
    if points.ndim != 3 or points.shape[1] != layout.n_points or n_frames != layout.n_frames:
        raise TakeError(f"{where} is truncated or corrupt: ezc3d read {n_frames} of "
                        f"{layout.n_frames} frames.")  # fmt: skip
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise TakeError(f"{where} has no usable frame rate ({rate_hz:g} Hz).")
    index = _match_labels(labels[: layout.n_points], marker_set, where)
    xyz = points[:3, index, :].transpose(2, 1, 0).copy()  # (frames, markers, 3)
    if residuals.shape == (1, layout.n_points, n_frames):
        xyz[(residuals[0, index, :] < 0.0).T] = np.nan
    xyz[~np.isfinite(xyz)] = np.nan
    units = layout.units or "not given (POINT:UNITS missing)"
    notes = [f"marker units: {units}", f"{n_frames} frames at {rate_hz:g} Hz, {layout.processor}"]
    mm_per_unit = MM_PER_UNIT.get((layout.units or "mm").strip().lower())
    if mm_per_unit is None:
        notes.append(f"unknown marker units {layout.units!r}: the noise is given as if in mm")
    return _take_from_markers(xyz, rate_hz, marker_set, max_gap_s, where, notes,
                              mm_per_unit or 1.0)  # fmt: skip


# -- CSV -----------------------------------------------------------------------------


def _csv_table(
    source: str | Path | bytes, max_bytes: int, name: str | None
) -> tuple[list[str], FloatArray, list[int], str]:
    """Header, numbers (empty cell → NaN) and file line of each row, of a CSV take."""
    data, where = _read_bytes(source, max_bytes, name)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise TakeError(f"{where} is not UTF-8 text (byte {exc.start}).") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise TakeError(f"{where} is empty: no header line.")
    line_no = [k + 1 for k, ln in enumerate(text.splitlines()) if ln.strip()
               and not ln.lstrip().startswith("#")]  # fmt: skip
    try:
        rows = list(csv.reader(io.StringIO("\n".join(lines))))
    except csv.Error as exc:  # e.g. a field over the csv module's 128 kB limit
        raise TakeError(f"{where} is not a readable CSV table: {exc}.") from None
    header = [c.strip() for c in rows[0]]
    seen: dict[str, int] = {}
    for k, col in enumerate(header):
        if col in seen:
            raise TakeError(f"{where}: column {col!r} appears twice (columns {seen[col] + 1} "
                            f"and {k + 1}).")  # fmt: skip
        seen[col] = k
    body = rows[1:]
    if len(body) < 2:
        raise TakeError(f"{where} has {len(body)} data rows; a take needs at least 2.")
    width = len(header)
    table = np.empty((len(body), width))
    for i, row in enumerate(body):
        if len(row) != width:
            raise TakeError(f"{where}: line {line_no[i + 1]} has {len(row)} cells where the "
                            f"header has {width}.")  # fmt: skip
        try:
            table[i] = [float(c) if c.strip() else math.nan for c in row]
        except ValueError:
            j = next(j for j, c in enumerate(row) if c.strip() and not _is_number(c))
            raise TakeError(f"{where}: line {line_no[i + 1]}, column {j + 1} ({header[j]}): "
                            f"{row[j].strip()!r} is not a number.") from None  # fmt: skip
    if np.any(np.isinf(table)):
        i, j = (int(v[0]) for v in np.nonzero(np.isinf(table)))
        raise TakeError(f"{where}: line {line_no[i + 1]}, column {j + 1} ({header[j]}) "
                        f"is infinite.")  # fmt: skip
    return header, table, line_no[1:], where


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _time_axis(
    header: list[str], table: FloatArray, line_no: list[int], rate_hz: float | None, where: str
) -> tuple[FloatArray, float]:
    """Seconds from the first row, and the frame rate, from the first column."""
    kind = header[0].lower()
    if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise TakeError(f"{where}: the frame rate must be above 0 Hz, got {rate_hz:g} Hz.")
    col = table[:, 0]
    if kind not in ("time_s", "frame"):
        raise TakeError(f"{where}: the first column must be time_s or frame, not {header[0]!r}.")
    blank = np.flatnonzero(np.isnan(col))
    if blank.size:
        raise TakeError(f"{where}: line {line_no[blank[0]]} has no {kind}.")
    step = np.diff(col)
    if np.any(step <= 0.0):
        i = int(np.flatnonzero(step <= 0.0)[0]) + 1
        raise TakeError(f"{where}: {kind} at line {line_no[i]} ({col[i]:g}) does not increase "
                        f"from line {line_no[i - 1]} ({col[i - 1]:g}).")  # fmt: skip
    if kind == "frame":
        if rate_hz is None:
            raise TakeError(f"{where}: a frame column needs the frame rate (rate_hz).")
        if np.any(step != 1.0):
            i = int(np.flatnonzero(step != 1.0)[0]) + 1
            raise TakeError(f"{where}: frame numbers jump from {col[i - 1]:g} to {col[i]:g} "
                            f"at line {line_no[i]}.")  # fmt: skip
        return (col - col[0]) / rate_hz, rate_hz
    median = float(np.median(step))
    # 10 %: times printed to the millisecond at 120 Hz wobble by 8 %; a dropped frame is 100 %.
    off = np.abs(step - median) > 0.1 * median
    if np.any(off):
        i = int(np.flatnonzero(off)[0]) + 1
        raise TakeError(f"{where}: time_s is irregular at line {line_no[i]}: a step of "
                        f"{step[i - 1]:.4g} s, the median is {median:.4g} s.")  # fmt: skip
    measured = 1.0 / median
    if rate_hz is not None and abs(measured - rate_hz) > 0.01 * rate_hz:
        raise TakeError(f"{where}: time_s gives {measured:.4g} Hz, not the {rate_hz:g} Hz given.")
    return col - col[0], rate_hz if rate_hz is not None else measured


def read_marker_csv(
    source: str | Path | bytes,
    marker_set: MarkerSet = PAPER_MARKERS,
    rate_hz: float | None = None,
    *,
    max_bytes: int = MAX_TAKE_BYTES,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    name: str | None = None,
) -> Take:
    """A take from a CSV table of marker positions (layout in ``docs/mirror.md``).

    Header: ``time_s`` (seconds, regular) or ``frame`` (consecutive integers,
    needs ``rate_hz``), then ``<MARKER>_x, <MARKER>_y, <MARKER>_z`` for each
    marker of ``marker_set`` in any order; other columns are ignored; an empty
    cell is an occluded coordinate; lines starting with ``#`` are comments.

    Raises:
        TakeError: one sentence naming the marker, line or column.
    """
    header, table, line_no, where = _csv_table(source, max_bytes, name)
    t, rate = _time_axis(header, table, line_no, rate_hz, where)
    lower = {c.lower(): k for k, c in enumerate(header)}
    cols: list[int] = []
    missing: list[str] = []
    for marker in marker_set.names:
        for axis in "xyz":
            k = lower.get(f"{marker}_{axis}".lower())
            if k is None:
                missing.append(f"{marker}_{axis}")
            else:
                cols.append(k)
    if missing:
        markers_missing = sorted({m.rsplit("_", 1)[0] for m in missing},
                                 key=marker_set.names.index)  # fmt: skip
        whole = [m for m in markers_missing if all(f"{m}_{a}" in missing for a in "xyz")]
        what = (f"lacks marker(s) {', '.join(whole)}" if whole == markers_missing
                else f"lacks column(s) {', '.join(missing)}")  # fmt: skip
        shown = ", ".join(header[1:7]) + (", ..." if len(header) > 7 else "")
        raise TakeError(f"{where} {what} (its columns: {shown or 'none'}).")
    points = table[:, cols].reshape(-1, MARKERS_PER_HAND, 3)
    return _take_from_markers(points, rate, marker_set, max_gap_s, where,
                              [f"{len(t)} rows at {rate:.4g} Hz"])  # fmt: skip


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
    return (f"{finger}: frames {g.start_frame}-{g.end_frame} {what} ({t0:.3f}-{t1:.3f} s, "
            f"{g.duration_s(rate_hz):.3f} s){edge}, left as gap")  # fmt: skip


def read_angle_csv(
    source: str | Path | bytes,
    rate_hz: float | None = None,
    *,
    max_bytes: int = MAX_TAKE_BYTES,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    name: str | None = None,
) -> Take:
    """A take from a CSV of five bending angles: ``time_s`` (or ``frame``), ``thumb_rad`` ...

    Columns ``thumb_rad, index_rad, middle_rad, ring_rad, little_rad`` in any
    order, radians; an empty cell is a missing angle (short runs filled, long
    ones flagged, per finger).

    Raises:
        TakeError: one sentence naming the column or line.
    """
    header, table, line_no, where = _csv_table(source, max_bytes, name)
    t, rate = _time_axis(header, table, line_no, rate_hz, where)
    missing = [c for c in ANGLE_COLUMNS if c not in header]
    if missing:
        raise TakeError(f"{where} lacks column(s) {', '.join(missing)} "
                        f"(it has {', '.join(header[1:]) or 'none'}).")  # fmt: skip
    angles = table[:, [header.index(c) for c in ANGLE_COLUMNS]]
    filled, bad, n_filled = _angle_gaps(angles, rate, max_gap_s)
    if np.all(np.isnan(filled)):
        raise TakeError(f"{where} holds no angle at all (every cell is empty).")
    notes = [f"filled {n_filled} missing angles in gaps of at most {max_gap_s:g} s"]
    return Take(t, filled, rate, bad, where, notes)


def write_angle_csv(take: Take) -> str:
    """A take as an angle CSV that :func:`read_angle_csv` reads back (empty cell = NaN)."""
    out = io.StringIO()
    out.write(f"# {take.source}, {take.rate_hz:.6g} Hz\n")
    out.write(",".join(("time_s", *ANGLE_COLUMNS)) + "\n")
    for t, row in zip(take.t_s, take.angles_rad, strict=True):
        cells = ["" if math.isnan(v) else f"{v:.6f}" for v in row]
        out.write(f"{t:.6f}," + ",".join(cells) + "\n")
    return out.getvalue()


# -- live sources ---------------------------------------------------------------------


@runtime_checkable
class AngleSource(Protocol):
    """A live source of the healthy hand's angles."""

    def pull(self) -> list[Sample]:
        """Every sample that arrived since the last pull, oldest first; never blocks.

        Each is ``(timestamp_s, angles_rad (5,))``, the timestamp on
        ``time.perf_counter()``'s clock, NaN for a finger that could not be measured.

        Raises:
            SourceError: the source is lost.
        """
        ...

    def close(self) -> None:
        """Release the source. Safe to call twice."""
        ...


def lsl_to_perf_counter_s() -> float:
    """``time.perf_counter() - pylsl.local_clock()``, measured in the tightest of 9 brackets.

    On Linux both read CLOCK_MONOTONIC and this is ~1 µs; measuring it keeps
    timestamps right where the two clocks differ (other systems, other builds).
    """
    import pylsl  # type: ignore[import-untyped]  # noqa: PLC0415  (loads liblsl)

    best = (math.inf, 0.0)
    for _ in range(9):
        a = time.perf_counter()
        b = pylsl.local_clock()
        c = time.perf_counter()
        best = min(best, (c - a, 0.5 * (a + c) - b))
    return best[1]


def resolve_lsl_stream(*, name: str | None = None, stream_type: str | None = None,
                       source_id: str | None = None, timeout_s: float = 2.0,
                       unique_wait_s: float = 0.2) -> Any:  # fmt: skip
    """The one LSL stream with these properties (its ``pylsl.StreamInfo``).

    liblsl answers as soon as one stream matches; a second one with the same name (the
    other hand?) may answer a moment later, so this waits ``unique_wait_s`` more for it
    and refuses if one does (a duplicate that starts later is not noticed).

    Raises:
        ParameterError: no property given, or one empty or with a quote.
        SourceError: none found within ``timeout_s``, or more than one.
    """
    import pylsl  # noqa: PLC0415

    props = {"name": name, "type": stream_type, "source_id": source_id}
    given = {k: v for k, v in props.items() if v is not None}
    if not given:
        raise ParameterError("name", "give the stream's name, stream_type or source_id")
    for k, v in given.items():
        if not v or "'" in v:
            raise ParameterError(k, f"must be a non-empty name without quotes, got {v!r}")
    what = " and ".join(f"{k} {v!r}" for k, v in given.items())

    def resolve(minimum: int, wait_s: float) -> list[Any]:
        if len(given) == 1:
            ((prop, value),) = given.items()
            return list(pylsl.resolve_byprop(prop, value, minimum=minimum, timeout=wait_s))
        predicate = " and ".join(f"{k}='{v}'" for k, v in given.items())
        return list(pylsl.resolve_bypred(predicate, minimum=minimum, timeout=wait_s))

    infos = resolve(1, timeout_s)
    if len(infos) == 1 and unique_wait_s > 0:
        infos = resolve(2, unique_wait_s) or infos
    if not infos:
        raise SourceError(f"no LSL stream with {what} found within {timeout_s:g} s")
    if len(infos) > 1:
        ids = ", ".join(repr(i.source_id() or i.hostname()) for i in infos)
        raise SourceError(f"{len(infos)} LSL streams match {what} ({ids}); "
                          f"give source_id to choose one")  # fmt: skip
    return infos[0]


def open_lsl_inlet(info: Any, buffer_s: int, timeout_s: float) -> tuple[Any, float]:
    """An open inlet on the stream ``info`` and its clock offset to this machine, s.

    Raises:
        SourceError: the stream did not answer within ``timeout_s``.
    """
    import pylsl  # noqa: PLC0415

    inlet = pylsl.StreamInlet(info, max_buflen=buffer_s, recover=True)
    try:
        inlet.open_stream(timeout=timeout_s)
        return inlet, inlet.time_correction(timeout=timeout_s)
    except RuntimeError as exc:  # pylsl's TimeoutError and LostError
        inlet.close_stream()
        raise SourceError(f"LSL stream {info.name()!r} did not answer within "
                          f"{timeout_s:g} s: {exc}") from None  # fmt: skip


class LslAngleSource:
    """A Lab Streaming Layer inlet for the healthy hand (layouts in ``docs/mirror.md``).

    The stream is found by ``name``, ``stream_type`` and/or ``source_id`` within
    ``timeout_s``, and must be unique: after the first answer the source waits
    ``unique_wait_s`` more for a second stream that matches, and refuses if one
    does (a duplicate that starts later is not noticed). Its layout follows from
    its channel count:

    * 5 channels: bending angles, rad, in ``FINGERS`` order;
    * 48 channels: the 16 markers of ``marker_set`` in :attr:`MarkerSet.names`
      order, x, y, z each (any length unit; NaN = occluded), converted to angles
      by :func:`~pamcore.mirror.bending_angles_from_points` (no gap filling live:
      a finger with an occluded marker reads NaN for that sample).

    Any other count is refused at connection with :class:`SourceError`.

    Clocks: a sample's LSL timestamp is on the sender's ``local_clock()``;
    ``inlet.time_correction()`` (refreshed by liblsl in the background, read at
    every pull) maps it onto this machine's ``local_clock()``, and a measured
    constant maps that onto ``time.perf_counter()``. liblsl's own processing
    flags (clocksync, dejitter) are not used: the correction stays visible
    (:attr:`clock_offset_s`) and timestamps are not smoothed, so a stalled
    sender shows as old timestamps rather than being regressed away.
    """

    def __init__(
        self,
        *,
        name: str | None = None,
        stream_type: str | None = None,
        source_id: str | None = None,
        marker_set: MarkerSet = PAPER_MARKERS,
        timeout_s: float = 2.0,
        unique_wait_s: float = 0.2,
        buffer_s: int = 10,
    ) -> None:
        import pylsl  # noqa: PLC0415

        info = resolve_lsl_stream(name=name, stream_type=stream_type, source_id=source_id,
                                  timeout_s=timeout_s, unique_wait_s=unique_wait_s)  # fmt: skip
        self.stream_name: str = info.name()
        self.channel_count: int = info.channel_count()
        self.nominal_rate_hz: float = info.nominal_srate()
        if info.channel_format() == pylsl.cf_string:
            raise SourceError(f"LSL stream {self.stream_name!r} carries text; expected numbers")
        self.kind: Literal["angles", "markers"]
        if self.channel_count == LSL_ANGLE_CHANNELS:
            self.kind = "angles"
        elif self.channel_count == LSL_MARKER_CHANNELS:
            self.kind = "markers"
        else:
            raise SourceError(
                f"LSL stream {self.stream_name!r} has {self.channel_count} channels; expected "
                f"{LSL_ANGLE_CHANNELS} (finger angles, rad) or {LSL_MARKER_CHANNELS} "
                f"({MARKERS_PER_HAND} markers × x, y, z)"
            )
        self.marker_set = marker_set
        self._inlet: Any
        self._inlet, self.clock_offset_s = open_lsl_inlet(info, buffer_s, timeout_s)
        self._to_perf_s = lsl_to_perf_counter_s()

    def pull(self) -> list[Sample]:
        if self._inlet is None:
            raise SourceError(f"LSL stream {self.stream_name!r} is closed")
        try:
            values, stamps = self._inlet.pull_chunk(timeout=0.0, max_samples=4096, as_numpy=True)
            if len(stamps) == 0:
                return []
            self.clock_offset_s = self._inlet.time_correction(timeout=0.0)
        except RuntimeError as exc:
            raise SourceError(f"LSL stream {self.stream_name!r} is lost: {exc}") from None
        x = np.asarray(values, dtype=np.float64)
        x[~np.isfinite(x)] = np.nan
        if self.kind == "markers":
            angles = bending_angles_from_points(x.reshape(-1, MARKERS_PER_HAND, 3))
        else:
            angles = x
        t = np.asarray(stamps, dtype=np.float64) + self.clock_offset_s + self._to_perf_s
        return [(float(ti), angles[k].copy()) for k, ti in enumerate(t)]

    def close(self) -> None:
        inlet, self._inlet = getattr(self, "_inlet", None), None
        if inlet is not None:
            inlet.close_stream()

    def __enter__(self) -> LslAngleSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class GloveAngleSource:
    """A second glove on the healthy hand, used for its flex sensors only.

    It reads frames and never commands a valve: it holds no safety supervisor
    and makes no :class:`~hardware.driver.SupervisedCommand`. It connects the
    driver if needed, and ``close()`` disconnects it (which vents: the safe
    state, and no pressure for the healthy hand's glove). A frame whose
    ``healthy`` flag is false reads NaN on every finger; timestamps are the
    driver's (``time.perf_counter()`` for the shipped drivers on a real clock).
    """

    def __init__(self, driver: GloveDriver) -> None:
        self._driver: GloveDriver | None = driver
        self.name = f"healthy-hand {driver.name}"
        self._last_sequence: int | None = None
        if not driver.is_connected:
            try:
                driver.connect()
            except HardwareError as exc:
                raise SourceError(f"{self.name}: {exc}") from exc

    def pull(self) -> list[Sample]:
        driver = self._driver
        if driver is None:
            raise SourceError(f"{self.name} is closed")
        try:
            frame = driver.read_frame()
        except HardwareError as exc:
            raise SourceError(f"{self.name}: {exc}") from exc
        if self._last_sequence is not None and frame.sequence <= self._last_sequence:
            return []
        self._last_sequence = frame.sequence
        angles = np.array(frame.angles_rad, dtype=np.float64)
        if not frame.healthy:
            angles[:] = np.nan
        return [(float(frame.timestamp_s), angles)]

    def close(self) -> None:
        driver, self._driver = self._driver, None
        if driver is not None:
            driver.disconnect()

    def __enter__(self) -> GloveAngleSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
            bad.append(f"all fingers: no sample for {step[i]:.3f} s after "
                       f"t = {t[i] - t[0]:.3f} s (the source stalled)")  # fmt: skip
        if self.dropped_out_of_order:
            bad.append(f"all fingers: {self.dropped_out_of_order} samples arrived out of "
                       f"order and were dropped")  # fmt: skip
        if self.dropped_full:
            bad.append(f"all fingers: the recording stopped at {self.max_samples} samples; "
                       f"{self.dropped_full} later ones were dropped")  # fmt: skip
        notes = [f"filled {n_filled} NaN angles in gaps of at most {max_gap_s:g} s",
                 f"median rate {rate:.4g} Hz"]  # fmt: skip
        return Take(t - t[0], angles, rate, bad, self.source, notes)

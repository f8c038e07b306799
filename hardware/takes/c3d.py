"""Motion-capture takes from C3D files: :func:`check_c3d` validates a file's header and
parameter section in Python, because ezc3d crashes the process (segmentation fault,
abort) or hangs on some corrupt files; only then does :func:`read_c3d` let ezc3d read
it."""

from __future__ import annotations

import math
import struct
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hardware.takes.markers import _take_from_markers
from hardware.takes.take import (
    DEFAULT_MAX_GAP_S,
    MAX_TAKE_BYTES,
    Take,
    TakeError,
    _read_bytes,
)
from pamcore.mirror import (
    PAPER_MARKERS,
    MarkerSet,
)

MM_PER_UNIT = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
"""POINT:UNITS a take may give its markers in; anything else is taken as mm, and said."""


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
        raise TakeError(
            f"{where} is inconsistent: the header gives {rates[0][1]:g} Hz, "
            f"POINT:RATE {rate_hz:g} Hz."
        )
    labels: list[str] = []
    for k in range(1, 100):
        p = param("POINT", "LABELS" if k == 1 else f"LABELS{k}")
        if p is None:
            break
        labels += _strings(r, p)
    if len(labels) < n_points:
        raise TakeError(
            f"{where} names {len(labels)} markers in POINT:LABELS but holds {n_points}."
        )
    units_p = param("POINT", "UNITS")
    units = _strings(r, units_p)[0] if units_p is not None and _strings(r, units_p) else None
    analog_used = param("ANALOG", "USED")
    if analog_used is not None and analog_samples > 0:
        channels = int(_values(r, analog_used)[0]) if math.prod(analog_used.dims) else 0
        if channels * analog_samples != analog_per_frame:
            raise TakeError(
                f"{where} is corrupt: {channels} analog channels × {analog_samples} "
                f"samples per frame ≠ {analog_per_frame} in the header."
            )
    _check_rotations(r, param, size, where)
    n_frames = last - first + 1
    start_p, end_p = param("TRIAL", "ACTUAL_START_FIELD"), param("TRIAL", "ACTUAL_END_FIELD")
    if last == 65535 and start_p is not None and end_p is not None:
        # Over 65535 frames: the header cannot count them; TRIAL holds two 16-bit words each.
        s, e = (_values(r, p) for p in (start_p, end_p))
        if len(s) >= 2 and len(e) >= 2:
            n_frames = (
                (int(e[0]) % 65536 + 65536 * (int(e[1]) % 65536))
                - (int(s[0]) % 65536 + 65536 * (int(s[1]) % 65536))
                + 1
            )
    if n_frames <= 0:
        raise TakeError(f"{where} has no frames (first frame {first}, last frame {last}).")
    if data_block < pblock + n_blocks:
        raise TakeError(
            f"{where} is corrupt: its data section (block {data_block}) starts "
            f"inside the parameter section."
        )
    word = 4 if scale < 0 else 2
    frame_bytes = (4 * n_points + analog_per_frame) * word
    data_start = (data_block - 1) * _BLOCK
    whole = max((size - data_start) // frame_bytes, 0)
    if whole < n_frames:
        raise TakeError(
            f"{where} is truncated: it holds {whole} of its {n_frames} frames "
            f"(data ends in frame {whole + 1})."
        )
    return C3dLayout(
        _PROCESSORS[proc], n_points, n_frames, rate_hz, scale < 0, tuple(labels[:n_points]), units
    )


def _check_rotations(r: _Reader, param: Any, size: int, where: str) -> None:
    """The ROTATION group (ezc3d 1.7.2 hangs on a negative ROTATION:RATIO)."""
    limits = {"RATIO": 100, "USED": 1000}
    for name, high in limits.items():
        p = param("ROTATION", name)
        if p is None or p.type == -1 or not math.prod(p.dims):
            continue
        value = _values(r, p)[0]
        if not (math.isfinite(value) and 0 <= value <= high):
            raise TakeError(f"{where} is corrupt: ROTATION:{name} is {value:g} (allowed 0-{high}).")
    used, start = param("ROTATION", "USED"), param("ROTATION", "DATA_START")
    if used is not None and start is not None and used.type != -1 and math.prod(used.dims):
        block = _values(r, start)[0] if start.type != -1 and math.prod(start.dims) else 0
        if _values(r, used)[0] > 0 and not 1 <= block <= size // _BLOCK:
            raise TakeError(
                f"{where} is corrupt: ROTATION:DATA_START is block {block:g}, outside the file."
            )


def _match_labels(labels: Sequence[str], marker_set: MarkerSet, where: str) -> list[int]:
    """Index of each marker of ``marker_set`` in ``labels``.

    A label matches a marker exactly or, failing that, after a ``Subject:``
    prefix (Vicon writes ``"Anna:INDEX_PIP"``).
    """
    exact: dict[str, int] = {}
    suffix: dict[str, list[int]] = {}
    for k, label in enumerate(labels):
        if label in exact:
            raise TakeError(
                f"{where} has marker {label!r} twice (points {exact[label] + 1} and {k + 1})."
            )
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
            raise TakeError(
                f"{where} has marker {marker} under several subjects: "
                f"{', '.join(labels[k] for k in suffix[marker])}."
            )
        else:
            missing.append(marker)
    if missing:
        shown = ", ".join(labels[:8]) + (", ..." if len(labels) > 8 else "")
        raise TakeError(f"{where} lacks marker(s) {', '.join(missing)} (it has {shown or 'none'}).")
    return out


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
        raise TakeError(
            f"{where} is truncated or corrupt: ezc3d read {n_frames} of {layout.n_frames} frames."
        )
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
    return _take_from_markers(xyz, rate_hz, marker_set, max_gap_s, where, notes, mm_per_unit or 1.0)

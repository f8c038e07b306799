"""Takes from CSV tables: marker positions (:func:`read_marker_csv`) or five bending
angles (:func:`read_angle_csv`, written back by :func:`write_angle_csv`); layouts in
``docs/mirror.md``."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from hardware.takes.markers import _take_from_markers
from hardware.takes.take import (
    DEFAULT_MAX_GAP_S,
    MAX_TAKE_BYTES,
    Take,
    TakeError,
    _angle_gaps,
    _read_bytes,
)
from pamcore.mirror import (
    MARKERS_PER_HAND,
    PAPER_MARKERS,
    MarkerSet,
)
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS

ANGLE_COLUMNS: tuple[str, ...] = tuple(f"{f}_rad" for f in FINGERS)
"""Columns of an angle CSV after the time column: ``thumb_rad`` ... ``little_rad``."""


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
    line_no = [
        k + 1
        for k, ln in enumerate(text.splitlines())
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    try:
        rows = list(csv.reader(io.StringIO("\n".join(lines))))
    except csv.Error as exc:  # e.g. a field over the csv module's 128 kB limit
        raise TakeError(f"{where} is not a readable CSV table: {exc}.") from None
    header = [c.strip() for c in rows[0]]
    seen: dict[str, int] = {}
    for k, col in enumerate(header):
        if col in seen:
            raise TakeError(
                f"{where}: column {col!r} appears twice (columns {seen[col] + 1} and {k + 1})."
            )
        seen[col] = k
    body = rows[1:]
    if len(body) < 2:
        raise TakeError(f"{where} has {len(body)} data rows; a take needs at least 2.")
    width = len(header)
    table = np.empty((len(body), width))
    for i, row in enumerate(body):
        if len(row) != width:
            raise TakeError(
                f"{where}: line {line_no[i + 1]} has {len(row)} cells where the header has {width}."
            )
        try:
            table[i] = [float(c) if c.strip() else math.nan for c in row]
        except ValueError:
            j = next(j for j, c in enumerate(row) if c.strip() and not _is_number(c))
            raise TakeError(
                f"{where}: line {line_no[i + 1]}, column {j + 1} ({header[j]}): "
                f"{row[j].strip()!r} is not a number."
            ) from None
    if np.any(np.isinf(table)):
        i, j = (int(v[0]) for v in np.nonzero(np.isinf(table)))
        raise TakeError(
            f"{where}: line {line_no[i + 1]}, column {j + 1} ({header[j]}) is infinite."
        )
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
        raise TakeError(
            f"{where}: {kind} at line {line_no[i]} ({col[i]:g}) does not increase "
            f"from line {line_no[i - 1]} ({col[i - 1]:g})."
        )
    if kind == "frame":
        if rate_hz is None:
            raise TakeError(f"{where}: a frame column needs the frame rate (rate_hz).")
        if np.any(step != 1.0):
            i = int(np.flatnonzero(step != 1.0)[0]) + 1
            raise TakeError(
                f"{where}: frame numbers jump from {col[i - 1]:g} to {col[i]:g} "
                f"at line {line_no[i]}."
            )
        return (col - col[0]) / rate_hz, rate_hz
    median = float(np.median(step))
    # 10 %: times printed to the millisecond at 120 Hz wobble by 8 %; a dropped frame is 100 %.
    off = np.abs(step - median) > 0.1 * median
    if np.any(off):
        i = int(np.flatnonzero(off)[0]) + 1
        raise TakeError(
            f"{where}: time_s is irregular at line {line_no[i]}: a step of "
            f"{step[i - 1]:.4g} s, the median is {median:.4g} s."
        )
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
        markers_missing = sorted({m.rsplit("_", 1)[0] for m in missing}, key=marker_set.names.index)
        whole = [m for m in markers_missing if all(f"{m}_{a}" in missing for a in "xyz")]
        what = (
            f"lacks marker(s) {', '.join(whole)}"
            if whole == markers_missing
            else f"lacks column(s) {', '.join(missing)}"
        )
        shown = ", ".join(header[1:7]) + (", ..." if len(header) > 7 else "")
        raise TakeError(f"{where} {what} (its columns: {shown or 'none'}).")
    points = table[:, cols].reshape(-1, MARKERS_PER_HAND, 3)
    return _take_from_markers(
        points, rate, marker_set, max_gap_s, where, [f"{len(t)} rows at {rate:.4g} Hz"]
    )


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
        raise TakeError(
            f"{where} lacks column(s) {', '.join(missing)} "
            f"(it has {', '.join(header[1:]) or 'none'})."
        )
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

"""CSV and JSON for analysis: a session's samples, and statistics across sessions.

Units are in the column names (``index_measured_rad``, ``rmse_rad``, ``started_at_utc``);
angles are radians, as in the API. Numbers are written so that they read back as the
stored numbers: samples at their channel's stored resolution (0.001 rad, 0.1 kPa, 1 µs),
statistics as the shortest text that gives the same float.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import Engine

from backend.reports.history import SessionRecord, TherapyHistory, stored_blocks
from backend.storage.codec import CHANNELS, TIME_RESOLUTION_S, SampleBlock
from pamcore.parameters import FINGERS
from pamcore.simulation import TrackingRun

# -- a session's samples ---------------------------------------------------------------------

SAMPLE_COLUMNS: tuple[str, ...] = (
    "t_s",
    *(f"{finger}_{name}" for name, _ in CHANNELS for finger in FINGERS),
)
"""``t_s``, then each channel for each finger: ``thumb_desired_rad`` … ``little_pressure_b_kpa``."""


def _decimals(resolution: float) -> int:
    return max(0, round(-math.log10(resolution)))


_ROW_FORMAT = ",".join(
    [f"%.{_decimals(TIME_RESOLUTION_S)}f"]
    + [f"%.{_decimals(res)}f" for _, res in CHANNELS for _ in FINGERS]
)


def sample_csv_header() -> str:
    return ",".join(SAMPLE_COLUMNS) + "\n"


def sample_csv_text(block: SampleBlock) -> str:
    """The CSV lines of one block of samples; a missing reading is an empty cell."""
    table = np.column_stack(
        [block.t_s, *(block.channels[name] for name, _ in CHANNELS)]
    )  # (n, 1 + 6 × 5), in SAMPLE_COLUMNS order (each channel's columns are its fingers)
    table += 0.0  # no "-0.000"
    if not table.shape[0]:
        return ""
    text = "\n".join([_ROW_FORMAT % tuple(row) for row in table.tolist()]) + "\n"
    # Fixed-point formats never print "nan" for a number, so this touches missing cells only.
    return text.replace("nan", "")


def sample_csv(engine: Engine, run_id: int) -> Iterator[str]:
    """A run's samples as CSV: the header, then one piece per stored chunk (about a second
    of samples), decoded as it is sent, so an hour streams in constant memory."""
    yield sample_csv_header()
    for block in stored_blocks(engine, run_id):
        yield sample_csv_text(block)


def tracking_block(run: TrackingRun) -> SampleBlock:
    """A bench run's every step as the session's samples: one analysis serves both."""
    return SampleBlock(
        t_s=run.t_s,
        channels={
            "desired_rad": run.desired_rad,
            "measured_rad": run.measured_rad,
            "command_a_kpa": run.pressure_cmd_kpa[:, :, 0],
            "command_b_kpa": run.pressure_cmd_kpa[:, :, 1],
            "pressure_a_kpa": run.pressure_kpa[:, :, 0],
            "pressure_b_kpa": run.pressure_kpa[:, :, 1],
        },
    )


CSV_ROWS_PER_WRITE = 10_000


def write_sample_csv(path: Path, block: SampleBlock) -> None:
    """``block`` as the session samples CSV (:func:`sample_csv`'s text) in ``path``.

    Written beside it and renamed into place, so ``path`` is either the whole file or
    untouched.

    Raises:
        ValueError: naming the file, when it cannot be written.
    """
    tmp = path.with_name(f".{path.name}.partial")
    try:
        with tmp.open("w", encoding="utf-8", newline="") as out:
            out.write(sample_csv_header())
            for start in range(0, len(block.t_s), CSV_ROWS_PER_WRITE):
                rows = slice(start, start + CSV_ROWS_PER_WRITE)
                part = SampleBlock(block.t_s[rows], {k: v[rows] for k, v in block.channels.items()})
                out.write(sample_csv_text(part))
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ValueError(f"cannot write {path}: {exc.strerror or exc}") from None


def sample_json(run_id: int, block: SampleBlock, points: int | None) -> Iterator[str]:
    """A run's samples as JSON columns, written a slice at a time (not as Python objects:
    a session-hour's 10 million numbers would take gigabytes that way).

    ``{"run_id", "fingers", "every", "t_s": [...], "desired_rad": [[5 floats], ...], ...}``;
    with ``points``, every ``every``-th sample so that at most ``points`` remain. A missing
    reading is ``null``.
    """
    n = len(block.t_s)
    step = 1 if points is None or n <= points else -(-n // points)
    head = {"run_id": run_id, "fingers": list(FINGERS), "every": step}
    yield _dumps(head)[:-1]
    for name, values in (("t_s", block.t_s), *((c, block.channels[c]) for c, _ in CHANNELS)):
        yield f',"{name}":'
        yield from _json_array(values[::step])
    yield "}"


def _dumps(value: object) -> str:
    return json.dumps(value, separators=(",", ":"))


def _json_array(values: np.ndarray, rows: int = 10_000) -> Iterator[str]:
    """A numpy array as a JSON array, ``rows`` at a time; NaN as ``null``."""
    yield "["
    for start in range(0, len(values), rows):
        text = _dumps(values[start : start + rows].tolist())[1:-1]
        # json writes a float NaN as the bare word NaN, nothing else: it is safe to replace.
        yield ("," if start else "") + text.replace("NaN", "null")
    yield "]"


# -- statistics across sessions --------------------------------------------------------------

STATISTIC_UNITS: dict[str, str] = {
    "session_id": "",
    "started_at_utc": "ISO 8601, UTC",
    "ended_at_utc": "ISO 8601, UTC; empty while running",
    "status": "completed, aborted, faulted, running or paused",
    "mode": "",
    "controller": "",
    "finger": "thumb, index, middle, ring or little",
    "exercised": "whether the session moved this finger (CSV: 1 or 0)",
    "samples": "count of valid samples (100 Hz)",
    "max_error_rad": "rad",
    "mean_error_rad": "rad",
    "rmse_rad": "rad",
    "reached_flexion_rad": "rad",
    "repetitions": "count",
    "planned_repetitions": "count",
    "peak_rad": "rad",
    "period_s": "s",
    "duration_s": "s, wall time from start to end (start-up and pauses included)",
    "active_s": "s, time the glove was tracking: what the statistics are over",
}
"""Every column of the statistics export and its unit (or meaning)."""
STATISTIC_COLUMNS: tuple[str, ...] = tuple(STATISTIC_UNITS)


def _session_rows(s: SessionRecord) -> Iterator[dict[str, Any]]:
    common: dict[str, Any] = {
        "session_id": s.id,
        "started_at_utc": s.started_at.isoformat(),
        "ended_at_utc": None if s.ended_at is None else s.ended_at.isoformat(),
        "status": s.status,
        "mode": s.mode,
        "controller": s.controller,
        "planned_repetitions": s.planned_repetitions,
        "peak_rad": s.peak_rad,
        "period_s": s.period_s,
        "duration_s": s.duration_s,
        "active_s": s.active_s,
    }
    for r in s.statistics:
        yield {
            **common,
            "finger": r.finger,
            "exercised": r.finger in s.fingers,
            "samples": r.samples,
            "max_error_rad": r.max_error_rad,
            "mean_error_rad": r.mean_error_rad,
            "rmse_rad": r.rmse_rad,
            "reached_flexion_rad": r.reached_flexion_rad,
            "repetitions": r.repetitions,
        }


def statistic_rows(history: TherapyHistory) -> list[dict[str, Any]]:
    """One row per session and finger, oldest session first; a session that has not ended
    has no statistics yet, and so no rows."""
    return [
        {column: row[column] for column in STATISTIC_COLUMNS}
        for s in history.sessions
        for row in _session_rows(s)
    ]


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def statistics_csv(rows: list[dict[str, Any]]) -> str:
    """The rows as CSV, header first; floats as their shortest exact text."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(STATISTIC_COLUMNS)
    for row in rows:
        writer.writerow([_cell(row[c]) for c in STATISTIC_COLUMNS])
    return out.getvalue()

"""The reports' charts as PNG bytes: matplotlib's object API on the Agg canvas.

No ``pyplot``: its global state (the current figure) is not safe across the server's
threads, while a ``Figure`` with its own ``FigureCanvasAgg`` is independent of every other.
Charts must read when printed in black and white: each finger has its own line style and
marker as well as its own colour (Okabe and Ito's palette, safe for colour-blind readers),
desired and measured differ by line style, bars by hatching. Angles are drawn in degrees.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import date, datetime, timedelta

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.dates import AutoDateLocator, ConciseDateFormatter, date2num
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from pamcore.model import FloatArray
from pamcore.parameters import FINGERS

DPI = 150
MAX_POINTS = 3000
"""Points per line: more than a printed page resolves, fewer than a long session has."""


@dataclass(frozen=True)
class FingerStyle:
    colour: str
    line: str | tuple[float, tuple[float, ...]]
    marker: str


FINGER_STYLES: dict[str, FingerStyle] = {
    "thumb": FingerStyle("#000000", "-", "o"),
    "index": FingerStyle("#0072B2", "--", "s"),
    "middle": FingerStyle("#D55E00", "-.", "^"),
    "ring": FingerStyle("#009E73", ":", "D"),
    "little": FingerStyle("#CC79A7", (0, (6.0, 2.0, 1.0, 2.0, 1.0, 2.0)), "v"),
}
assert tuple(FINGER_STYLES) == FINGERS


def _figure(width_in: float, height_in: float, top_in: float = 0.3) -> Figure:
    """A figure with fixed margins (in inches, so they do not scale with its size): the
    sizes are fixed, and constrained layout would cost most of the rendering time."""
    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(
        left=0.75 / width_in,
        right=1 - 0.12 / width_in,
        top=1 - top_in / height_in,
        bottom=0.5 / height_in,
    )
    return fig


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _thin(n: int) -> slice:
    return slice(None, None, max(1, math.ceil(n / MAX_POINTS)))


@dataclass(frozen=True)
class TimeWindow:
    title: str
    start_s: float
    end_s: float


def tracking_windows(duration_s: float, detail_s: float = 60.0) -> list[TimeWindow]:
    """The whole session when it is short; else its first and last ``detail_s`` (where a
    learning controller adapts, and where it has settled), side by side."""
    if duration_s <= 2 * detail_s:
        return [TimeWindow("whole session", -math.inf, math.inf)]
    return [
        TimeWindow(f"first {detail_s:.0f} s", -math.inf, detail_s),
        TimeWindow(f"last {detail_s:.0f} s", duration_s - detail_s, math.inf),
    ]


def tracking_chart(
    t_s: FloatArray,
    desired_rad: FloatArray,
    measured_rad: FloatArray,
    fingers: Sequence[str],
    width_in: float = 7.0,
) -> bytes:
    """Desired (dashed) against measured (solid) angle, one row per finger, degrees."""
    t = np.asarray(t_s, dtype=np.float64) - (float(t_s[0]) if len(t_s) else 0.0)
    windows = tracking_windows(float(t[-1]) if len(t) else 0.0)
    rows = [FINGERS.index(f) for f in fingers] or list(range(len(FINGERS)))
    fig = _figure(width_in, 1.05 * len(rows) + 0.6)
    axes = fig.subplots(
        len(rows),
        len(windows),
        sharey=True,
        squeeze=False,
        gridspec_kw={"hspace": 0.32, "wspace": 0.05},
    )
    for col, window in enumerate(windows):
        inside = (t >= window.start_s) & (t <= window.end_s)
        tw = t[inside]
        step = _thin(tw.shape[0])
        for row, i in enumerate(rows):
            ax = axes[row][col]
            ax.plot(
                tw[step],
                np.degrees(desired_rad[inside, i][step]),
                color="black",
                linestyle="--",
                linewidth=1.1,
                label="desired",
            )
            ax.plot(
                tw[step],
                np.degrees(measured_rad[inside, i][step]),
                color=FINGER_STYLES["index"].colour,
                linestyle="-",
                linewidth=1.4,
                label="measured",
            )
            ax.grid(True, color="#bbbbbb", linewidth=0.5)
            ax.tick_params(labelsize=7)
            if col == 0:
                ax.set_ylabel(f"{FINGERS[i]}\nangle (°)", fontsize=8)
            if row == 0:
                ax.set_title(window.title, fontsize=9)
            if row == len(rows) - 1:
                ax.set_xlabel("time since start (s)", fontsize=8)
    axes[0][0].legend(loc="upper right", fontsize=7, frameon=True)
    return _png(fig)


def error_over_session_chart(
    t_s: FloatArray,
    error_rad: FloatArray,
    fingers: Sequence[str],
    cycle_s: float | None,
    width_in: float = 7.0,
) -> bytes:
    """RMS tracking error per movement cycle (a point per repetition; several cycles per
    point in a very long session), per finger, degrees. Windows of a whole cycle, because
    shorter ones would mostly show where in the cycle they fell."""
    t = np.asarray(t_s, dtype=np.float64) - float(t_s[0])
    span = max(float(t[-1]), 1e-9)
    window = cycle_s if cycle_s and cycle_s > 0 else span / 60.0
    window *= max(1, math.ceil(span / window / 120))
    bins = max(1, math.floor(span / window + 1e-9))  # a trailing partial cycle joins the last
    index = np.minimum((t // window).astype(int), bins - 1)
    fig = _figure(width_in, 2.6)
    ax = fig.add_subplot()
    ends = np.minimum((np.arange(bins) + 1) * window, span)
    for finger in fingers:
        i = FINGERS.index(finger)
        e = error_rad[:, i]
        ok = np.isfinite(e)
        sums = np.bincount(index[ok], weights=e[ok] ** 2, minlength=bins)
        counts = np.bincount(index[ok], minlength=bins)
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.degrees(np.sqrt(sums / counts))
        style = FINGER_STYLES[finger]
        ax.plot(
            ends,
            rms,
            color=style.colour,
            linestyle=style.line,
            marker=style.marker,
            markersize=3.5,
            linewidth=1.2,
            label=finger,
            markevery=max(1, bins // 20),
        )
    ax.set_xlabel(f"time since start (s); one point per {window:g} s", fontsize=8)
    ax.set_ylabel("RMS error (°)", fontsize=8)
    ax.set_ylim(0, None)
    ax.grid(True, color="#bbbbbb", linewidth=0.5)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=7, ncols=5, loc="lower center")
    return _png(fig)


def per_finger_trend_chart(
    when: Sequence[datetime],
    values_rad: Mapping[str, Sequence[float | None]],
    ylabel: str,
    width_in: float = 7.0,
    height_in: float = 2.8,
) -> bytes:
    """One line per finger across sessions (a value per session, ``None`` for a finger the
    session did not move), degrees, dated x axis."""
    fig = _figure(width_in, height_in)
    ax = fig.add_subplot()
    # Naive local times: the axis shows the clinic's dates, as the caller converted them.
    x = np.array([w.replace(tzinfo=None) for w in when], dtype="datetime64[s]")
    for finger, values in values_rad.items():
        y = np.array([np.nan if v is None else math.degrees(v) for v in values])
        _trend_line(ax, x, y, FINGER_STYLES[finger], finger, markevery=max(1, len(x) // 25))
    _dated(ax, ylabel)
    ax.legend(fontsize=7, ncols=5, loc="best")
    return _png(fig)


def _trend_line(
    ax: Axes, x: np.ndarray, y: FloatArray, style: FingerStyle, label: str, markevery: int = 1
) -> None:
    """One line of a trend chart, in its own colour, line style and marker."""
    ax.plot(
        x,
        y,
        color=style.colour,
        linestyle=style.line,
        marker=style.marker,
        markersize=4,
        linewidth=1.2,
        label=label,
        markevery=markevery,
    )


def _dated(ax: Axes, ylabel: str) -> None:
    """A dated x axis, the y label and grid of a trend chart."""
    locator = AutoDateLocator(minticks=3, maxticks=8)  # type: ignore[no-untyped-call]
    ax.xaxis.set_major_locator(locator)
    ax.xaxis.set_major_formatter(ConciseDateFormatter(locator))  # type: ignore[no-untyped-call]
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(True, color="#bbbbbb", linewidth=0.5)
    ax.tick_params(labelsize=7)


def score_trend_chart(
    lines: Mapping[str, tuple[Sequence[datetime], Sequence[float | None]]],
    ylabel: str,
    y_max: float,
    y_labels: Sequence[str] | None = None,
    width_in: float = 7.0,
    height_in: float = 2.2,
) -> bytes:
    """Clinical scale scores across assessments: one line per label, each with its own
    dates (naive local times, as the caller converted them), from 0 to ``y_max``.
    ``y_labels`` names the whole-number positions 0, 1, … of an ordinal scale (the
    Modified Ashworth grades), evenly spaced: ranks, not distances. A finger's line is
    drawn in that finger's style; other lines take the styles in turn; the legend stands
    above the plot, so no line hides behind it."""
    fig = _figure(width_in, height_in, top_in=0.4)
    ax = fig.add_subplot()
    styles = list(FINGER_STYLES.values())
    for k, (label, (when, values)) in enumerate(lines.items()):
        _trend_line(
            ax,
            np.array([w.replace(tzinfo=None) for w in when], dtype="datetime64[s]"),
            np.array([np.nan if v is None else v for v in values], dtype=np.float64),
            FINGER_STYLES.get(label, styles[k % len(styles)]),
            label,
        )
    if y_labels is not None:
        ax.set_yticks(range(len(y_labels)), list(y_labels))
    else:
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(-0.04 * y_max, y_max * 1.04)
    days = {w.date() for when, _ in lines.values() for w in when}
    if len(days) == 1:  # one day: a week around it, not the years the locator would choose
        (day,) = days
        week = (day - timedelta(days=3), day + timedelta(days=4))
        ax.set_xlim(*(float(date2num(d)) for d in week))  # type: ignore[no-untyped-call]
    _dated(ax, ylabel)
    ax.legend(fontsize=7, ncols=5, loc="lower left", bbox_to_anchor=(0.0, 1.0), frameon=False)
    return _png(fig)


def adherence_chart(
    weeks: Sequence[date],
    scheduled: Sequence[int],
    held: Sequence[int],
    completed: Sequence[int],
    width_in: float = 7.0,
) -> bytes:
    """Sessions per week: scheduled (hatched), held (grey), completed (black)."""
    fig = _figure(width_in, 2.2)
    ax = fig.add_subplot()
    x = np.arange(len(weeks))
    w = 0.27
    ax.bar(
        x - w, scheduled, w, facecolor="white", edgecolor="black", hatch="///", label="scheduled"
    )
    ax.bar(x, held, w, facecolor="#999999", edgecolor="black", label="held")
    ax.bar(x + w, completed, w, facecolor="black", edgecolor="black", label="completed")
    step = max(1, len(weeks) // 12)
    ax.set_xticks(x[::step], [d.strftime("%d %b") for d in weeks][::step], fontsize=7)
    ax.set_xlabel("week starting (Monday)", fontsize=8)
    ax.set_ylabel("sessions", fontsize=8)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(0, max([*scheduled, *held, 1]) * 1.35)  # room for the legend above the bars
    ax.tick_params(labelsize=7)
    ax.grid(True, axis="y", color="#bbbbbb", linewidth=0.5)
    ax.legend(fontsize=7, ncols=3, loc="upper left")
    return _png(fig)

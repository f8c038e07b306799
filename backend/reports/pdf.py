"""The session report and the progress report as PDF (reportlab's platypus for layout,
:mod:`backend.reports.charts` for the plots).

Each call builds its own document and figures from plain records, so reports render in
parallel threads. The text is set in DejaVu Sans (shipped with matplotlib, the same face as
the charts), which covers every character a name or a message may hold; reportlab's
built-in fonts cover Latin-1 only. Angles are degrees, as the headers say.
"""

from __future__ import annotations

import io
import math
import threading
from collections.abc import Sequence
from datetime import UTC, date, datetime, timedelta, tzinfo
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import matplotlib
import numpy as np
from reportlab.lib import colors  # type: ignore[import-untyped]
from reportlab.lib.enums import TA_LEFT, TA_RIGHT  # type: ignore[import-untyped]
from reportlab.lib.pagesizes import A4  # type: ignore[import-untyped]
from reportlab.lib.styles import ParagraphStyle  # type: ignore[import-untyped]
from reportlab.lib.units import mm  # type: ignore[import-untyped]
from reportlab.lib.utils import ImageReader  # type: ignore[import-untyped]
from reportlab.pdfbase import pdfmetrics  # type: ignore[import-untyped]
from reportlab.pdfbase.ttfonts import TTFont  # type: ignore[import-untyped]
from reportlab.platypus import (  # type: ignore[import-untyped]
    CondPageBreak,
    Image,
    KeepTogether,
    Paragraph,
    SimpleDocTemplate,
    Table,
    TableStyle,
)

from backend.reports import charts
from backend.reports.history import (
    STOPPED_EARLY,
    AngleSeries,
    PatientRecord,
    ScaleRecord,
    SessionRecord,
    TherapyHistory,
)
from backend.reports.summary import (
    deg,
    duration,
    finger_trends,
    progress_summary,
    session_summary,
    trend_sessions,
)
from backend.scales.definitions import (
    ARAT_MAX,
    FUGL_MEYER_HAND_MAX,
    FUGL_MEYER_WRIST_MAX,
    MAS_FINGERS,
    MAS_GRADES,
    SCALE_TITLES,
    fugl_meyer_totals,
)
from backend.sessions.schemas import FingerStatisticOut, SafetyEventOut
from backend.sessions.service import (
    DEFAULT_HEALTHY_EXTENSION_RAD,
    DEFAULT_HEALTHY_FLEXION_RAD,
    MIRROR_RANGE_FRACTION,
)
from pamcore.parameters import FINGERS

FONT = "DejaVuSans"
BOLD = "DejaVuSans-Bold"
_FACES = {
    FONT: "DejaVuSans",
    BOLD: "DejaVuSans-Bold",
    "DejaVuSans-Oblique": "DejaVuSans-Oblique",
    "DejaVuSans-BoldOblique": "DejaVuSans-BoldOblique",
}
_fonts_lock = threading.Lock()
_fonts_ready = False

PAGE_W, PAGE_H = A4
MARGIN = 16 * mm
FRAME_W = PAGE_W - 2 * MARGIN
MAX_EVENT_ROWS = 200
"""Safety events listed in a progress report; the rest are counted."""
NOT_A_DEVICE = "Research and clinical-trial software, not a certified medical device."


def _register_fonts() -> None:
    global _fonts_ready  # noqa: PLW0603 - once per process, under the lock
    with _fonts_lock:
        if _fonts_ready:
            return
        ttf = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
        for name, file in _FACES.items():
            pdfmetrics.registerFont(TTFont(name, str(ttf / f"{file}.ttf")))
        pdfmetrics.registerFontFamily(
            FONT,
            normal=FONT,
            bold=BOLD,
            italic="DejaVuSans-Oblique",
            boldItalic="DejaVuSans-BoldOblique",
        )
        _fonts_ready = True


_STYLES: dict[str, Any] = {
    "title": ParagraphStyle("title", fontName=BOLD, fontSize=16, leading=20, spaceAfter=2),
    "subtitle": ParagraphStyle(
        "subtitle",
        fontName=FONT,
        fontSize=10,
        leading=13,
        textColor=colors.HexColor("#333333"),
        spaceAfter=8,
    ),
    "h2": ParagraphStyle(
        "h2", fontName=BOLD, fontSize=11.5, leading=14, spaceBefore=10, spaceAfter=4
    ),
    "body": ParagraphStyle(
        "body", fontName=FONT, fontSize=9.5, leading=12.5, alignment=TA_LEFT, spaceAfter=4
    ),
    "note": ParagraphStyle(
        "note",
        fontName=FONT,
        fontSize=7.5,
        leading=9.5,
        textColor=colors.HexColor("#444444"),
        spaceAfter=4,
    ),
    "cell": ParagraphStyle("cell", fontName=FONT, fontSize=8, leading=9.5),
    "head": ParagraphStyle("head", fontName=BOLD, fontSize=8, leading=9.5),
    "head_right": ParagraphStyle(
        "head_right", fontName=BOLD, fontSize=8, leading=9.5, alignment=TA_RIGHT
    ),
    "cell_right": ParagraphStyle(
        "cell_right", fontName=FONT, fontSize=8, leading=9.5, alignment=TA_RIGHT
    ),
}


def _p(text: str, style: str = "body") -> Paragraph:
    return Paragraph(text, _STYLES[style])


def _text(value: object) -> str:
    """User or database text, safe inside a paragraph's markup."""
    return escape(str(value))


def _when(at: datetime | None, tz: tzinfo, fmt: str = "%d %b %Y %H:%M") -> str:
    return "–" if at is None else at.astimezone(tz).strftime(fmt)


def _tz_name(tz: tzinfo) -> str:
    return str(tz)


def _image(png: bytes, width: float = FRAME_W) -> Image:
    w_px, h_px = ImageReader(io.BytesIO(png)).getSize()
    return Image(io.BytesIO(png), width=width, height=width * h_px / w_px)


_GRID = [
    ("FONT", (0, 0), (-1, -1), FONT, 8),
    ("FONT", (0, 0), (-1, 0), BOLD, 8),
    ("LINEBELOW", (0, 0), (-1, 0), 0.8, colors.black),
    ("LINEBELOW", (0, 1), (-1, -1), 0.25, colors.HexColor("#999999")),
    ("VALIGN", (0, 0), (-1, -1), "TOP"),
    ("TOPPADDING", (0, 0), (-1, -1), 2),
    ("BOTTOMPADDING", (0, 0), (-1, -1), 2),
    ("LEFTPADDING", (0, 0), (-1, -1), 3),
    ("RIGHTPADDING", (0, 0), (-1, -1), 3),
]


CELL_PAD = 6.0 + 0.5
"""A cell's left plus right padding (``_GRID``: 3 pt each side), pt, and half a point
for rounding: a word exactly as wide as its column would still be split."""


def _words_width(text: str, font: str, size: float) -> tuple[float, float]:
    """The width of ``text``'s widest word and of the whole text on one line, pt."""
    widest = max((pdfmetrics.stringWidth(w, font, size) for w in text.split()), default=0.0)
    return widest, pdfmetrics.stringWidth(text, font, size)


def column_widths(rows: Sequence[Sequence[str]], frame_w: float = FRAME_W) -> list[float]:
    """Column widths from the content: each column at least its widest word (header in
    bold), so no word breaks and no text runs into the next column; the room left is
    shared in proportion to how much more each column would need to fit on one line.
    The table never exceeds ``frame_w``, and fills it only when its text needs it."""
    n = len(rows[0])
    least = [0.0] * n
    whole = [0.0] * n
    for k, row in enumerate(rows):
        font = BOLD if k == 0 else FONT
        for i, text in enumerate(row):
            word, line = _words_width(text, font, 8)
            least[i] = max(least[i], word + CELL_PAD)
            whole[i] = max(whole[i], line + CELL_PAD)
    if sum(whole) <= frame_w:
        return whole
    spare = frame_w - sum(least)
    if spare <= 0:  # more columns than the page holds: shrink them all alike
        return [w * frame_w / sum(least) for w in least]
    need = [w - m for w, m in zip(whole, least, strict=True)]
    return [m + spare * d / sum(need) for m, d in zip(least, need, strict=True)]


def _table(rows: Sequence[Sequence[str]], numeric_from: int = 1) -> Table:
    """A table with a bold header row, repeated on each page, laid out from its content
    (:func:`column_widths`); every cell wraps at word boundaries; columns from
    ``numeric_from`` right-aligned."""
    widths = column_widths(rows)

    def cell(text: str, k: int, i: int) -> Paragraph:
        style = ("head" if k == 0 else "cell") + ("_right" if i >= numeric_from else "")
        return _p(_text(text), style)

    cells = [[cell(text, k, i) for i, text in enumerate(row)] for k, row in enumerate(rows)]
    table = Table(cells, colWidths=widths, repeatRows=1, hAlign="LEFT")
    table.setStyle(TableStyle([*_GRID, ("VALIGN", (0, 0), (-1, 0), "BOTTOM")]))
    return table


def _facts(pairs: Sequence[tuple[str, str]], columns: int = 2) -> Table:
    """Label-value pairs in ``columns`` side-by-side columns."""
    cells: list[list[object]] = []
    per_row = [pairs[i : i + columns] for i in range(0, len(pairs), columns)]
    for chunk in per_row:
        row: list[object] = []
        for label, value in chunk:
            row += [_p(f"<b>{_text(label)}</b>", "cell"), _p(_text(value), "cell")]
        row += [""] * (2 * columns - len(row))
        cells.append(row)
    label_w, value_w = 30 * mm, FRAME_W / columns - 30 * mm
    table = Table(cells, colWidths=[label_w, value_w] * columns, hAlign="LEFT")
    table.setStyle(
        TableStyle(
            [
                ("VALIGN", (0, 0), (-1, -1), "TOP"),
                ("TOPPADDING", (0, 0), (-1, -1), 1.5),
                ("BOTTOMPADDING", (0, 0), (-1, -1), 1.5),
                ("LINEBELOW", (0, 0), (-1, -1), 0.25, colors.HexColor("#cccccc")),
            ]
        )
    )
    return table


def _num(rad: float | None, decimals: int = 2) -> str:
    """Degrees as a bare number for a table whose header carries the unit."""
    if rad is None or not math.isfinite(rad):
        return "–"
    return f"{math.degrees(rad):.{decimals}f}"


STATISTICS_HEADER = (
    "Finger",
    "Max error (°)",
    "Mean error (°)",
    "RMSE (°)",
    "Reached flexion (°)",
    "Repetitions",
    "Samples",
)


def statistics_rows(results: Sequence[FingerStatisticOut], moved: Sequence[str]) -> list[list[str]]:
    """Table 3's columns (max, mean and RMS error per finger), degrees, plus reached
    flexion, repetitions and valid samples; a finger the session did not move is marked."""
    rows = [list(STATISTICS_HEADER)]
    for r in results:
        name = r.finger if r.finger in moved else f"{r.finger} (at rest)"
        rows.append(
            [
                name,
                _num(r.max_error_rad),
                _num(r.mean_error_rad),
                _num(r.rmse_rad),
                _num(r.reached_flexion_rad),
                str(r.repetitions),
                f"{r.samples:,}",
            ]
        )
    return rows


def _events_table(
    events: Sequence[tuple[int | None, SafetyEventOut]], tz: tzinfo, limit: int = MAX_EVENT_ROWS
) -> list[Any]:
    if not events:
        return [_p("No safety events.")]
    with_session = any(run is not None for run, _ in events)
    header: list[str] = [
        *(["Session"] if with_session else []),
        "Time",
        "Alarm",
        "Priority",
        "Finger",
        "Latched",
        "Message",
    ]
    rows: list[list[str]] = [header]
    for run, e in events[:limit]:
        rows.append(
            [
                *([str(run)] if with_session else []),
                _when(e.at, tz, "%d %b %H:%M:%S"),
                e.alarm,
                e.priority,
                e.finger or "–",
                "yes" if e.latched else "no",
                e.message,
            ]
        )
    out: list[Any] = [_table(rows, numeric_from=len(header))]
    if len(events) > limit:
        out.append(
            _p(f"… and {len(events) - limit} more (all are in the session reports).", "note")
        )
    return out


class _Pages:
    """Header and footer of every page."""

    def __init__(self, title: str, patient_code: str, generated: str) -> None:
        self.title = title
        self.patient_code = patient_code
        self.generated = generated

    def __call__(self, canvas: Any, doc: Any) -> None:
        canvas.saveState()
        canvas.setFont(FONT, 7.5)
        canvas.setFillColor(colors.HexColor("#333333"))
        top = PAGE_H - MARGIN + 6 * mm
        canvas.drawString(MARGIN, top, f"pamdash · {self.title} · {self.patient_code}")
        canvas.drawRightString(PAGE_W - MARGIN, top, f"generated {self.generated}")
        canvas.setLineWidth(0.4)
        canvas.line(MARGIN, top - 2, PAGE_W - MARGIN, top - 2)
        canvas.drawString(MARGIN, MARGIN - 8 * mm, f"{NOT_A_DEVICE} Angles in degrees.")
        canvas.drawRightString(PAGE_W - MARGIN, MARGIN - 8 * mm, f"page {doc.page}")
        canvas.restoreState()


def _build(story: list[Any], title: str, patient_code: str, tz: tzinfo) -> bytes:
    _register_fonts()
    buf = io.BytesIO()
    generated = datetime.now(UTC).astimezone(tz).strftime("%d %b %Y %H:%M ") + _tz_name(tz)
    doc = SimpleDocTemplate(
        buf,
        pagesize=A4,
        leftMargin=MARGIN,
        rightMargin=MARGIN,
        topMargin=MARGIN,
        bottomMargin=MARGIN,
        title=f"pamdash {title} {patient_code}",
        author="pamdash",
        subject=title,
        creator="pamdash",
    )
    pages = _Pages(title, patient_code, generated)
    doc.build(story, onFirstPage=pages, onLaterPages=pages)
    return buf.getvalue()


def _settings_pairs(s: SessionRecord) -> list[tuple[str, str]]:
    p = s.parameters
    c = s.controller_settings
    pairs = [("Mode", s.mode)]
    peaks = s.finger_peaks_rad
    if peaks and len(set(peaks.values())) > 1:
        pairs.append(("Peak flexion", ", ".join(f"{f} {deg(v)}" for f, v in peaks.items())))
    elif s.peak_rad is not None:
        pairs.append(("Peak flexion", f"{deg(s.peak_rad)} ({s.peak_rad:.3f} rad)"))
    if s.period_s is not None:
        pairs.append(("Cycle", f"{s.period_s:g} s"))
    if s.planned_repetitions is not None:
        pairs.append(("Repetitions planned", str(s.planned_repetitions)))
    if "fingers" in p or s.mode == "passive":
        pairs.append(("Fingers", ", ".join(s.fingers)))
    holds = [
        f"{k.removeprefix('hold_').removesuffix('_s')} {p[k]:g} s"
        for k in ("hold_peak_s", "hold_rest_s")
        if isinstance(p.get(k), int | float)
    ]
    if holds:
        pairs.append(("Holds", ", ".join(holds)))
    if s.mode == "mirror":
        pairs += _mirror_pairs(s)
    ctrl = str(c.get("name", s.controller))
    extra = ", ".join(f"{k} {v}" for k, v in c.items() if k != "name")
    pairs.append(("Controller", f"{ctrl} ({extra})" if extra else ctrl))
    return pairs


def _quoted(value: object) -> str:
    return f"“{value}”"


def _mirror_pairs(s: SessionRecord) -> list[tuple[str, str]]:
    """A mirror session's settings in words: where the healthy hand came from, how its
    range maps onto the affected hand's, how it was smoothed."""
    p = s.parameters
    given = p.get("source")
    source: dict[str, Any] = given if isinstance(given, dict) else {}
    kind = source.get("kind")
    pairs: list[tuple[str, str]] = []
    if kind == "take":
        name = s.settings.get("take_name")
        what = f"take {_quoted(name)}" if name else "a recorded take"
        pairs.append(("Source", f"{what} (id {source.get('take_id')}), played back once"))
    elif kind == "lsl":
        named = [
            f"named {_quoted(source['name'])}" if source.get("name") else "",
            f"of type {_quoted(source['stream_type'])}" if source.get("stream_type") else "",
        ]
        pairs.append(("Source", "live LSL stream " + " and ".join(n for n in named if n)))
    elif kind == "glove":
        pairs.append(("Source", f"live: the glove of station {source.get('station_id')}"))
    if kind in ("lsl", "glove") and isinstance(p.get("duration_s"), int | float):
        pairs.append(("Planned duration", duration(float(p["duration_s"]))))
    healthy = p.get("healthy_flexion_rad")
    if kind == "take":
        span = "the take's own range"
    elif isinstance(healthy, list):
        span = "the healthy hand's calibrated range (" + ", ".join(deg(v, 0) for v in healthy) + ")"
    else:
        span = (
            f"a healthy hand's usual range (flexion {deg(DEFAULT_HEALTHY_FLEXION_RAD, 0)}, "
            f"extension {deg(DEFAULT_HEALTHY_EXTENSION_RAD, 0)})"
        )
    share = f"{100 * MIRROR_RANGE_FRACTION:.0f} %"
    pairs.append(("Mapping", f"{span} onto {share} of the patient's measured range"))
    cutoff = p.get("cutoff_hz")
    if isinstance(cutoff, int | float) and cutoff > 0:
        delay_ms = 1000.0 / (2 * math.pi * cutoff)
        pairs.append(("Smoothing", f"low-pass at {cutoff:g} Hz (delay {delay_ms:.0f} ms)"))
    return pairs


def _session_charts(samples: AngleSeries | None, session: SessionRecord) -> list[Any]:
    if samples is None or len(samples) < 2:
        return [_p("No samples were stored for this session, so there is nothing to plot.")]
    desired, measured = samples.desired_rad, samples.measured_rad
    out: list[Any] = [
        KeepTogether(
            [
                _p("Desired and measured angle per finger (degrees)", "h2"),
                _p(
                    "Dashed: the planned (desired) angle; solid: the angle the flex sensor "
                    "measured. A long session shows its first and last minute.",
                    "note",
                ),
                _image(charts.tracking_chart(samples.t_s, desired, measured, session.fingers)),
            ]
        )
    ]
    cycle = session.period_s
    # n samples a period dt apart span (n - 1)·dt: three whole cycles of 15 s at 100 Hz
    # end at 44.99 s, one sample short of 45.
    dt = float(np.median(np.diff(samples.t_s)))
    if samples.t_s[-1] - samples.t_s[0] + dt >= 3 * (cycle or 10.0) - 1e-9:
        out.append(
            KeepTogether(
                [
                    _p("Tracking error over the session, cycle by cycle (RMS, degrees)", "h2"),
                    _image(
                        charts.error_over_session_chart(
                            samples.t_s, desired - measured, session.fingers, cycle
                        )
                    ),
                ]
            )
        )
    return out


def session_report(
    session: SessionRecord,
    patient: PatientRecord,
    samples: AngleSeries | None,
    tz: tzinfo = UTC,
) -> bytes:
    """The PDF of one session: facts, settings, Table 3 statistics, plots, safety events."""
    _register_fonts()
    status = session.status + (f": {session.end_reason}" if session.end_reason else "")
    facts = [
        ("Patient", patient.code),
        ("Affected side", patient.affected_side),
        ("Date", _when(session.started_at, tz, "%A %d %B %Y")),
        (
            "Time",
            f"{_when(session.started_at, tz, '%H:%M')}–{_when(session.ended_at, tz, '%H:%M')}"
            f" ({_tz_name(tz)})",
        ),
        ("Duration", duration(session.duration_s)),
        ("Tracking", f"{duration(session.active_s)} (the time the statistics are over)"),
        ("Therapist", session.therapist),
        ("Station", session.station),
        ("Booking", "ad hoc" if session.booking_id is None else f"booking {session.booking_id}"),
        ("Status", status),
    ]
    story: list[Any] = [
        _p("Session report", "title"),
        _p(f"Session {session.id} · patient {_text(patient.code)}", "subtitle"),
        _facts(facts),
        _p("Mode and settings", "h2"),
        _facts(_settings_pairs(session)),
        _p("Clinical record", "h2"),
        *_clinical_story(session),
        _p("Summary", "h2"),
        _p(_text(session_summary(session))),
        _p("Tracking statistics per finger (degrees)", "h2"),
    ]
    if session.statistics:
        story += [
            _table(statistics_rows(session.statistics, session.fingers)),
            _p(
                "As the paper's Table 3: the largest, the mean and the root-mean-square "
                "absolute difference between desired and measured angle over the session; "
                "reached flexion is the largest measured angle. The CSV export gives the same "
                "numbers in radians.",
                "note",
            ),
        ]
    else:
        story.append(_p("No statistics yet: they are computed when the session ends."))
    story += _session_charts(samples, session)
    if session.active_repetitions:
        story += [
            CondPageBreak(40 * mm),
            _p("Active training: assistance per repetition", "h2"),
            _table(active_rows(session)),
            _p(
                "Assistance: the glove's share of the help a repetition could have, 0-100 %, "
                "the mean over the fingers (docs/active.md); it falls when the patient "
                "reaches the target and rises when they do not.",
                "note",
            ),
        ]
    story += [
        CondPageBreak(40 * mm),
        _p("Safety events", "h2"),
        *_events_table([(None, e) for e in session.events], tz),
    ]
    return _build(story, "Session report", patient.code, tz)


def _clinical_words(s: SessionRecord) -> str:
    """Why the session was stopped early and the therapist's notes, as paragraph markup
    ("" when neither)."""
    parts = []
    if s.status in STOPPED_EARLY and s.end_reason:
        parts.append(f"Stopped because: {_text(s.end_reason)}.")
    if s.clinical is not None and s.clinical.notes:
        parts.append(_text(s.clinical.notes).replace("\n", "<br/>"))
    return " ".join(parts)


def _clinical_story(s: SessionRecord) -> list[Any]:
    """The therapist's record: pain before and after, why it was stopped, the notes."""
    note = s.clinical
    pairs: list[tuple[str, str]] = []
    if note is not None and note.pain_text:
        pairs.append(("Pain, before → after", note.pain_text + ", numeric rating scale"))
    if s.status in STOPPED_EARLY and s.end_reason:
        pairs.append(("Stopped because", s.end_reason))
    if note is not None:
        pairs.append(("Recorded", f"by {note.recorded_by}"))
    story: list[Any] = [_facts(pairs)] if pairs else []
    if note is not None and note.notes:
        story.append(_p("<b>Notes.</b> " + _text(note.notes).replace("\n", "<br/>")))
    if not story:
        story.append(_p("Nothing was recorded: no notes, no pain score.", "note"))
    return story


def active_rows(session: SessionRecord) -> list[list[str]]:
    """One row per scored repetition of an active session."""
    rows = [["Repetition", "Assistance", "Every finger reached the target", "Started by"]]
    for r in session.active_repetitions:
        rows.append([str(r.repetition), f"{100 * r.assistance:.0f} %",
                     "yes" if r.success else "no", r.initiated_by])  # fmt: skip
    return rows


def _active_progress_rows(history: TherapyHistory, tz: tzinfo) -> list[list[str]]:
    rows = [["Date", "Session", "Repetitions", "Reached", "Assistance first → last"]]
    for s in history.sessions:
        reps = s.active_repetitions
        if reps:
            rows.append([_when(s.started_at, tz, "%d %b %Y"), str(s.id), str(len(reps)),
                         str(sum(r.success for r in reps)),
                         f"{100 * reps[0].assistance:.0f} % → {100 * reps[-1].assistance:.0f} %",
                         ])  # fmt: skip
    return rows


# -- the progress report ---------------------------------------------------------------------


def _weeks(first: date, last: date) -> list[date]:
    monday = first - timedelta(days=first.weekday())
    weeks = []
    while monday <= last:
        weeks.append(monday)
        monday += timedelta(days=7)
    return weeks


def _weekly(history: TherapyHistory) -> tuple[list[date], list[int], list[int], list[int]]:
    tz = history.window.tz
    weeks = _weeks(history.window.first_day, history.window.last_day)
    index = {w: i for i, w in enumerate(weeks)}

    def week_of(at: datetime) -> int | None:
        day = at.astimezone(tz).date()
        return index.get(day - timedelta(days=day.weekday()))

    scheduled, held, completed = [0] * len(weeks), [0] * len(weeks), [0] * len(weeks)
    for b in history.scheduled:
        if (i := week_of(b.starts_at)) is not None:
            scheduled[i] += 1
    for s in history.sessions:
        if (i := week_of(s.started_at)) is not None:
            held[i] += 1
            completed[i] += s.status == "completed"
    return weeks, scheduled, held, completed


def _pooled(sessions: Sequence[SessionRecord]) -> list[FingerStatisticOut]:
    """Table 3 over many sessions, per finger: the largest max error, and the mean and RMS
    error over all their samples (each session weighted by its samples)."""
    pooled = []
    for finger in FINGERS:
        rs = [
            r
            for s in sessions
            if finger in s.fingers
            and (r := s.result(finger)) is not None
            and r.samples > 0
            and r.rmse_rad is not None
            and r.mean_error_rad is not None
        ]
        n = sum(r.samples for r in rs)
        if not n:
            pooled.append(FingerStatisticOut(finger=finger, samples=0, max_error_rad=None,
                                             mean_error_rad=None, rmse_rad=None,
                                             reached_flexion_rad=None, repetitions=0))  # fmt: skip
            continue
        pooled.append(
            FingerStatisticOut(
                finger=finger,
                samples=n,
                max_error_rad=max(r.max_error_rad or 0.0 for r in rs),
                mean_error_rad=sum((r.mean_error_rad or 0.0) * r.samples for r in rs) / n,
                rmse_rad=math.sqrt(sum((r.rmse_rad or 0.0) ** 2 * r.samples for r in rs) / n),
                reached_flexion_rad=max(
                    (r.reached_flexion_rad for r in rs if r.reached_flexion_rad is not None),
                    default=None,
                ),
                repetitions=sum(r.repetitions for r in rs),
            )
        )
    return pooled


def _trend_rows(sessions: Sequence[SessionRecord]) -> list[list[str]]:
    rows = [
        [
            "Finger",
            "Reached, early (°)",
            "Reached, late (°)",
            "Change (°)",
            "RMSE, early (°)",
            "RMSE, late (°)",
            "Change (°)",
        ]
    ]
    for t in finger_trends(sessions):
        rc, ec = t.reached_change_rad, t.rmse_change_rad
        rows.append(
            [
                t.finger,
                _num(t.early_reached_rad, 1),
                _num(t.late_reached_rad, 1),
                "–" if rc is None else f"{math.degrees(rc):+.1f}",
                _num(t.early_rmse_rad),
                _num(t.late_rmse_rad),
                "–" if ec is None else f"{math.degrees(ec):+.2f}",
            ]
        )
    return rows


def _session_rows(history: TherapyHistory, tz: tzinfo) -> list[list[str]]:
    rows: list[list[str]] = [
        [
            "Session",
            "Date",
            "Mode",
            "Status",
            "Duration",
            "Tracking",
            "Repetitions",
            "Reached (°)",
            "RMSE (°)",
            "Pain (0–10)",
            "Events",
        ]
    ]
    for s in history.sessions:
        planned = f" / {s.planned_repetitions}" if s.planned_repetitions else ""
        rows.append(
            [
                str(s.id),
                _when(s.started_at, tz),
                s.mode,
                s.status,
                duration(s.duration_s),
                duration(s.active_s),
                f"{s.repetitions}{planned}",
                _num(s.mean_reached_rad, 1),
                _num(s.mean_rmse_rad),
                "" if s.clinical is None else s.clinical.pain_text.removesuffix(" (0–10)"),
                str(len(s.events)),
            ]
        )
    return rows


def _mode_trends(ended: Sequence[SessionRecord], of_mode: str, tz: tzinfo) -> list[Any]:
    """Reached flexion and RMSE session by session, and the change per finger, over the
    sessions of one mode: a mirror session is not compared with a passive one."""
    when = [s.started_at.astimezone(tz) for s in ended]

    def series(attr: str) -> dict[str, list[float | None]]:
        return {
            f: [
                getattr(s.result(f), attr) if f in s.fingers and s.result(f) else None
                for s in ended
            ]
            for f in FINGERS
        }

    k = trend_sessions(len(ended))
    story: list[Any] = [
        KeepTogether(
            [
                _p(f"Flexion reached per finger, session by session{of_mode} (degrees)", "h2"),
                _image(
                    charts.per_finger_trend_chart(
                        when, series("reached_flexion_rad"), "reached flexion (°)"
                    )
                ),
            ]
        ),
        KeepTogether(
            [
                _p(
                    f"Tracking error (RMSE) per finger, session by session{of_mode} (degrees)", "h2"
                ),
                _image(
                    charts.per_finger_trend_chart(
                        when, series("rmse_rad"), "RMSE (°)", height_in=2.4
                    )
                ),
            ]
        ),
    ]
    if k:
        story += [
            CondPageBreak(45 * mm),
            _p(
                f"Change per finger{of_mode}: mean of the first {k} against the last {k} sessions"
                if k > 1
                else f"Change per finger{of_mode}: first against last session",
                "h2",
            ),
            _table(_trend_rows(ended)),
        ]
    return story


def progress_report(history: TherapyHistory, latest_samples: AngleSeries | None = None) -> bytes:
    """The PDF of a patient's progress over ``history.window``: summary, adherence,
    reached flexion and tracking error per finger over time, Table 3 over the window, the
    latest session's desired and measured angles, assessments and safety events."""
    _register_fonts()
    w, tz, a = history.window, history.window.tz, history.adherence
    patient = history.patient
    period = f"{w.first_day:%d %b %Y} – {w.last_day:%d %b %Y} ({_tz_name(tz)})"
    story: list[Any] = [
        _p("Progress report", "title"),
        _p(f"Patient {_text(patient.code)} · {_text(period)}", "subtitle"),
        _facts(
            [
                ("Patient", patient.code),
                ("Affected side", patient.affected_side),
                ("Period", period),
                ("Therapists", ", ".join(patient.therapists) or "–"),
            ]
        ),
        _p("Summary", "h2"),
        *[_p(_text(text)) for text in progress_summary(history)],
        _p("Adherence", "h2"),
    ]
    share = a.held_share
    adherence = [
        ["", "Value"],
        ["Scheduled sessions (bookings, not cancelled)", str(a.scheduled)],
        ["   held (a session was started from the booking)", str(a.held)],
        ["Cancelled bookings", str(a.cancelled)],
        ["Sessions", str(a.sessions)],
        ["   ad hoc (not booked)", str(a.ad_hoc)],
        ["   completed", str(a.completed)],
        ["   stopped early (aborted or faulted)", str(a.stopped_early)],
        ["   still in progress", str(a.in_progress)],
        ["Scheduled sessions held", "–" if share is None else f"{100 * share:.0f} %"],
        ["Minutes of therapy (glove tracking; start-up and pauses left out)", f"{a.minutes:.0f}"],
        [
            "Repetitions done / planned (passive sessions; mirror ones have no plan)",
            f"{a.repetitions} / {a.planned_repetitions}",
        ],
    ]
    story.append(_table(adherence))
    if history.sessions or history.scheduled:
        story.append(
            KeepTogether(
                [
                    _p("Sessions per week", "h2"),
                    _image(charts.adherence_chart(*_weekly(history))),
                ]
            )
        )
    ended = history.ended_sessions
    if not history.sessions:
        story.append(
            _p(
                "There are no sessions in this period, so there is nothing to chart: "
                "choose another period, or see the assessments below."
            )
        )
    if ended:
        for mode in history.modes:
            of_mode = f", {mode} sessions" if len(history.modes) > 1 else ""
            story += _mode_trends([s for s in ended if s.mode == mode], of_mode, tz)
        story += [
            CondPageBreak(45 * mm),
            _p("Tracking statistics per finger over the period (degrees)", "h2"),
            _table(statistics_rows(_pooled(ended), FINGERS)),
            _p(
                "Table 3's measures over every sample of the period's sessions: the largest "
                "error, and the mean and RMS error weighted by each session's samples.",
                "note",
            ),
        ]
    if history.sessions:
        story += [
            CondPageBreak(40 * mm),
            _p("Sessions", "h2"),
            _table(_session_rows(history, tz), numeric_from=4),
            _p(
                "Duration: from start to end; tracking: the time the glove was moving the "
                "fingers, which the statistics are over. Reached and RMSE: the mean over the "
                "fingers the session moved. Pain: before → after, as the patient rated it "
                "(0 none, 10 worst).",
                "note",
            ),
        ]
    recorded = [s for s in history.sessions if _clinical_words(s)]
    if recorded:
        # Paragraphs, not a table: a table's row cannot break across pages, a long note can.
        story += [
            CondPageBreak(40 * mm),
            _p("The therapists' notes, and why sessions were stopped", "h2"),
            *(
                _p(f"<b>Session {s.id}, {_when(s.started_at, tz)}.</b> {_clinical_words(s)}")
                for s in recorded
            ),
        ]
    if any(s.active_repetitions for s in history.sessions):
        story += [
            CondPageBreak(40 * mm),
            _p("Active training", "h2"),
            _table(_active_progress_rows(history, tz), numeric_from=2),
            _p(
                "Reached: repetitions in which every finger reached the target by the "
                "deadline. Assistance: the mean level over the fingers in the first and the "
                "last repetition of the session; lower is more of the movement done by the "
                "patient (docs/active.md).",
                "note",
            ),
        ]
    latest = ended[-1] if ended else None
    if latest is not None and latest_samples is not None and len(latest_samples) >= 2:
        story.append(
            KeepTogether(
                [
                    _p(
                        f"Latest session ({latest.id}, {_when(latest.started_at, tz)}): "
                        "desired and measured angle (degrees)",
                        "h2",
                    ),
                    _p("Dashed: desired; solid: measured.", "note"),
                    _image(
                        charts.tracking_chart(
                            latest_samples.t_s,
                            latest_samples.desired_rad,
                            latest_samples.measured_rad,
                            latest.fingers,
                        )
                    ),
                ]
            )
        )
    if history.ranges:
        rows: list[list[str]] = [["Measured", "Source", *(f"{f} flex / ext (°)" for f in FINGERS)]]
        for r in history.ranges:
            rows.append(
                [
                    _when(r.measured_at, tz),
                    r.source,
                    *(
                        f"{_num(fl, 0)} / {_num(ex, 0)}"
                        for fl, ex in zip(r.flexion_rad, r.extension_rad, strict=False)
                    ),
                ]
            )
        story += [
            CondPageBreak(40 * mm),
            _p("Range of motion assessments in the period (degrees)", "h2"),
            _table(rows, numeric_from=2),
        ]
    story += _scales_story(history, tz)
    events = [(s.id, e) for s in history.sessions for e in s.events]
    story += [CondPageBreak(40 * mm), _p("Safety events", "h2"), *_events_table(events, tz)]
    return _build(story, "Progress report", patient.code, tz)


def _change(values: Sequence[float], unit: str) -> str:
    if len(values) == 1:
        return f"one assessment in the period: {values[0]:g} {unit}"
    first, last = values[0], values[-1]
    return f"first to last assessment: {first:g} → {last:g} {unit} ({last - first:+g})"


def _scale_section(
    name: str,
    entries: Sequence[ScaleRecord],
    tz: tzinfo,
    header: Sequence[str],
    values: Sequence[tuple[str, Sequence[float | None]]],
    y_label: str,
    y_max: float,
    y_labels: Sequence[str] | None = None,
    cells: Sequence[Sequence[str]] | None = None,
    note: str = "",
) -> list[Any]:
    """One scale in the period: its trend (a line per value), a row per assessment (the
    values, or ``cells`` where they read otherwise), and ``note``."""
    when = [e.assessed_at.astimezone(tz) for e in entries]
    shown = cells or [
        ["–" if v is None else f"{v:g}" for v in row]
        for row in zip(*(v for _, v in values), strict=True)
    ]
    rows = [["Assessed", "Notes", *header]] + [
        [_when(e.assessed_at, tz), e.notes or "", *row]
        for e, row in zip(entries, shown, strict=True)
    ]
    chart = charts.score_trend_chart(
        {label: (when, series) for label, series in values}, y_label, y_max, y_labels
    )
    return [
        CondPageBreak(60 * mm),
        KeepTogether([_p(_text(SCALE_TITLES[name]), "h2"), _image(chart)]),
        _table(rows, numeric_from=2),
        *([_p(_text(note), "note")] if note else []),
    ]


def _scales_story(history: TherapyHistory, tz: tzinfo) -> list[Any]:
    """The clinical scales the therapists entered in the period, scale by scale: a trend
    and a row per assessment (``docs/assessments.md``)."""
    story: list[Any] = []
    if fm := history.scale("fugl-meyer"):
        sums = [fugl_meyer_totals(e.scores) for e in fm]
        wrist, hand, total = (
            [float(t[k]) for t in sums] for k in ("wrist_total", "hand_total", "total")
        )
        story += _scale_section(
            "fugl-meyer", fm, tz,
            [f"Wrist (0–{FUGL_MEYER_WRIST_MAX})", f"Hand (0–{FUGL_MEYER_HAND_MAX})",
             f"Total (0–{FUGL_MEYER_WRIST_MAX + FUGL_MEYER_HAND_MAX})"],
            [("wrist", wrist), ("hand", hand), ("wrist and hand", total)],
            "points", FUGL_MEYER_WRIST_MAX + FUGL_MEYER_HAND_MAX,
            note="Each item 0 (cannot), 1 (partly) or 2 (fully); "
            + _change(total, "points"),
        )  # fmt: skip
    if arat := history.scale("arat"):
        total = [float(e.scores["total"]) for e in arat]
        story += _scale_section(
            "arat", arat, tz, [f"Total (0–{ARAT_MAX})"], [("total", total)], "points", ARAT_MAX,
            note=_change(total, "points"),
        )  # fmt: skip
    if bbt := history.scale("box-and-block"):
        affected = [float(e.scores["affected_blocks"]) for e in bbt]
        other = [float(e.scores["unaffected_blocks"]) for e in bbt]
        share = [f"{100 * a / o:.0f} %" if o else "–" for a, o in zip(affected, other, strict=True)]
        story += _scale_section(
            "box-and-block", bbt, tz,
            ["Affected hand (blocks in 60 s)", "Other hand (blocks in 60 s)", "Affected / other"],
            [("affected hand", affected), ("other hand", other)],
            "blocks in 60 s", max(10.0, *affected, *other),
            cells=[[f"{a:g}", f"{o:g}", p] for a, o, p in zip(affected, other, share, strict=True)],
            note="Affected hand, " + _change(affected, "blocks"),
        )  # fmt: skip
    if mas := history.scale("modified-ashworth"):
        grades = [[e.scores["fingers"][f] for e in mas] for f in MAS_FINGERS]
        story += _scale_section(
            "modified-ashworth", mas, tz, [f"{f} (grade)" for f in MAS_FINGERS],
            [(f, [None if g is None else float(MAS_GRADES.index(g)) for g in row])
             for f, row in zip(MAS_FINGERS, grades, strict=True)],
            "grade", len(MAS_GRADES) - 1, MAS_GRADES,
            cells=[[g or "not tested" for g in row] for row in zip(*grades, strict=True)],
            note="Grades 0, 1, 1+, 2, 3, 4 of each finger's flexors, drawn evenly spaced: "
            "they are ranks, not distances.",
        )  # fmt: skip
    return story


__all__ = ["progress_report", "session_report", "statistics_rows"]

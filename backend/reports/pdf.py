"""The session report and the progress report as PDF, set with the layout kit
(:mod:`backend.reports.layout`), plotted by :mod:`backend.reports.charts`, their numbers
from :mod:`backend.reports.analytics` and their words from :mod:`backend.reports.summary`.

Each call builds its own document and figures from plain records, so reports render in
parallel threads. Angles are degrees, as the headers say.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from datetime import UTC, tzinfo
from typing import Any

import numpy as np
from reportlab.lib.units import mm  # type: ignore[import-untyped]
from reportlab.platypus import (  # type: ignore[import-untyped]
    CondPageBreak,
    KeepTogether,
)

from backend.reports import charts
from backend.reports.analytics import (
    finger_trends,
    pooled_statistics,
    trend_sessions,
    weekly_sessions,
)
from backend.reports.history import (
    STOPPED_EARLY,
    AngleSeries,
    PatientRecord,
    ScaleRecord,
    SessionRecord,
    TherapyHistory,
)
from backend.reports.layout import (
    build_pdf,
    data_table,
    degrees_cell,
    escaped,
    facts_table,
    image,
    local_time,
    para,
    register_fonts,
    tz_name,
)
from backend.reports.summary import (
    deg,
    duration,
    progress_summary,
    session_summary,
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

MAX_EVENT_ROWS = 200
"""Safety events listed in a progress report; the rest are counted."""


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
                degrees_cell(r.max_error_rad),
                degrees_cell(r.mean_error_rad),
                degrees_cell(r.rmse_rad),
                degrees_cell(r.reached_flexion_rad),
                str(r.repetitions),
                f"{r.samples:,}",
            ]
        )
    return rows


def _events_table(
    events: Sequence[tuple[int | None, SafetyEventOut]], tz: tzinfo, limit: int = MAX_EVENT_ROWS
) -> list[Any]:
    if not events:
        return [para("No safety events.")]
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
                local_time(e.at, tz, "%d %b %H:%M:%S"),
                e.alarm,
                e.priority,
                e.finger or "–",
                "yes" if e.latched else "no",
                e.message,
            ]
        )
    out: list[Any] = [data_table(rows, numeric_from=len(header))]
    if len(events) > limit:
        out.append(
            para(f"… and {len(events) - limit} more (all are in the session reports).", "note")
        )
    return out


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
        return [para("No samples were stored for this session, so there is nothing to plot.")]
    desired, measured = samples.desired_rad, samples.measured_rad
    out: list[Any] = [
        KeepTogether(
            [
                para("Desired and measured angle per finger (degrees)", "h2"),
                para(
                    "Dashed: the planned (desired) angle; solid: the angle the flex sensor "
                    "measured. A long session shows its first and last minute.",
                    "note",
                ),
                image(charts.tracking_chart(samples.t_s, desired, measured, session.fingers)),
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
                    para("Tracking error over the session, cycle by cycle (RMS, degrees)", "h2"),
                    image(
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
    register_fonts()
    status = session.status + (f": {session.end_reason}" if session.end_reason else "")
    facts = [
        ("Patient", patient.code),
        ("Affected side", patient.affected_side),
        ("Date", local_time(session.started_at, tz, "%A %d %B %Y")),
        (
            "Time",
            f"{local_time(session.started_at, tz, '%H:%M')}–"
            f"{local_time(session.ended_at, tz, '%H:%M')} ({tz_name(tz)})",
        ),
        ("Duration", duration(session.duration_s)),
        ("Tracking", f"{duration(session.active_s)} (the time the statistics are over)"),
        ("Therapist", session.therapist),
        ("Station", session.station),
        ("Booking", "ad hoc" if session.booking_id is None else f"booking {session.booking_id}"),
        ("Status", status),
    ]
    story: list[Any] = [
        para("Session report", "title"),
        para(f"Session {session.id} · patient {escaped(patient.code)}", "subtitle"),
        facts_table(facts),
        para("Mode and settings", "h2"),
        facts_table(_settings_pairs(session)),
        para("Clinical record", "h2"),
        *_clinical_story(session),
        para("Summary", "h2"),
        para(escaped(session_summary(session))),
        para("Tracking statistics per finger (degrees)", "h2"),
    ]
    if session.statistics:
        story += [
            data_table(statistics_rows(session.statistics, session.fingers)),
            para(
                "As the paper's Table 3: the largest, the mean and the root-mean-square "
                "absolute difference between desired and measured angle over the session; "
                "reached flexion is the largest measured angle. The CSV export gives the same "
                "numbers in radians.",
                "note",
            ),
        ]
    else:
        story.append(para("No statistics yet: they are computed when the session ends."))
    story += _session_charts(samples, session)
    if session.active_repetitions:
        story += [
            CondPageBreak(40 * mm),
            para("Active training: assistance per repetition", "h2"),
            data_table(active_rows(session)),
            para(
                "Assistance: the glove's share of the help a repetition could have, 0-100 %, "
                "the mean over the fingers (docs/active.md); it falls when the patient "
                "reaches the target and rises when they do not.",
                "note",
            ),
        ]
    story += [
        CondPageBreak(40 * mm),
        para("Safety events", "h2"),
        *_events_table([(None, e) for e in session.events], tz),
    ]
    return build_pdf(story, "Session report", patient.code, tz)


def _clinical_words(s: SessionRecord) -> str:
    """Why the session was stopped early and the therapist's notes, as paragraph markup
    ("" when neither)."""
    parts = []
    if s.status in STOPPED_EARLY and s.end_reason:
        parts.append(f"Stopped because: {escaped(s.end_reason)}.")
    if s.clinical is not None and s.clinical.notes:
        parts.append(escaped(s.clinical.notes).replace("\n", "<br/>"))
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
    story: list[Any] = [facts_table(pairs)] if pairs else []
    if note is not None and note.notes:
        story.append(para("<b>Notes.</b> " + escaped(note.notes).replace("\n", "<br/>")))
    if not story:
        story.append(para("Nothing was recorded: no notes, no pain score.", "note"))
    return story


def active_rows(session: SessionRecord) -> list[list[str]]:
    """One row per scored repetition of an active session."""
    rows = [["Repetition", "Assistance", "Every finger reached the target", "Started by"]]
    for r in session.active_repetitions:
        rows.append(
            [
                str(r.repetition),
                f"{100 * r.assistance:.0f} %",
                "yes" if r.success else "no",
                r.initiated_by,
            ]
        )
    return rows


def _active_progress_rows(history: TherapyHistory, tz: tzinfo) -> list[list[str]]:
    rows = [["Date", "Session", "Repetitions", "Reached", "Assistance first → last"]]
    for s in history.sessions:
        reps = s.active_repetitions
        if reps:
            rows.append(
                [
                    local_time(s.started_at, tz, "%d %b %Y"),
                    str(s.id),
                    str(len(reps)),
                    str(sum(r.success for r in reps)),
                    f"{100 * reps[0].assistance:.0f} % → {100 * reps[-1].assistance:.0f} %",
                ]
            )
    return rows


# -- the progress report ---------------------------------------------------------------------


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
                degrees_cell(t.early_reached_rad, 1),
                degrees_cell(t.late_reached_rad, 1),
                "–" if rc is None else f"{math.degrees(rc):+.1f}",
                degrees_cell(t.early_rmse_rad),
                degrees_cell(t.late_rmse_rad),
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
                local_time(s.started_at, tz),
                s.mode,
                s.status,
                duration(s.duration_s),
                duration(s.active_s),
                f"{s.repetitions}{planned}",
                degrees_cell(s.mean_reached_rad, 1),
                degrees_cell(s.mean_rmse_rad),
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
                para(f"Flexion reached per finger, session by session{of_mode} (degrees)", "h2"),
                image(
                    charts.per_finger_trend_chart(
                        when, series("reached_flexion_rad"), "reached flexion (°)"
                    )
                ),
            ]
        ),
        KeepTogether(
            [
                para(
                    f"Tracking error (RMSE) per finger, session by session{of_mode} (degrees)", "h2"
                ),
                image(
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
            para(
                f"Change per finger{of_mode}: mean of the first {k} against the last {k} sessions"
                if k > 1
                else f"Change per finger{of_mode}: first against last session",
                "h2",
            ),
            data_table(_trend_rows(ended)),
        ]
    return story


def progress_report(history: TherapyHistory, latest_samples: AngleSeries | None = None) -> bytes:
    """The PDF of a patient's progress over ``history.window``: summary, adherence,
    reached flexion and tracking error per finger over time, Table 3 over the window, the
    latest session's desired and measured angles, the range-of-motion assessments, the
    resistance index, the clinical scales and safety events."""
    register_fonts()
    w, tz, a = history.window, history.window.tz, history.adherence
    patient = history.patient
    period = f"{w.first_day:%d %b %Y} – {w.last_day:%d %b %Y} ({tz_name(tz)})"
    story: list[Any] = [
        para("Progress report", "title"),
        para(f"Patient {escaped(patient.code)} · {escaped(period)}", "subtitle"),
        facts_table(
            [
                ("Patient", patient.code),
                ("Affected side", patient.affected_side),
                ("Period", period),
                ("Therapists", ", ".join(patient.therapists) or "–"),
            ]
        ),
        para("Summary", "h2"),
        *[para(escaped(text)) for text in progress_summary(history)],
        para("Adherence", "h2"),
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
    story.append(data_table(adherence))
    if history.sessions or history.scheduled:
        story.append(
            KeepTogether(
                [
                    para("Sessions per week", "h2"),
                    image(charts.adherence_chart(*weekly_sessions(history))),
                ]
            )
        )
    ended = history.ended_sessions
    if not history.sessions:
        story.append(
            para(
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
            para("Tracking statistics per finger over the period (degrees)", "h2"),
            data_table(statistics_rows(pooled_statistics(ended), FINGERS)),
            para(
                "Table 3's measures over every sample of the period's sessions: the largest "
                "error, and the mean and RMS error weighted by each session's samples.",
                "note",
            ),
        ]
    if history.sessions:
        story += [
            CondPageBreak(40 * mm),
            para("Sessions", "h2"),
            data_table(_session_rows(history, tz), numeric_from=4),
            para(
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
            para("The therapists' notes, and why sessions were stopped", "h2"),
            *(
                para(f"<b>Session {s.id}, {local_time(s.started_at, tz)}.</b> {_clinical_words(s)}")
                for s in recorded
            ),
        ]
    if any(s.active_repetitions for s in history.sessions):
        story += [
            CondPageBreak(40 * mm),
            para("Active training", "h2"),
            data_table(_active_progress_rows(history, tz), numeric_from=2),
            para(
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
                    para(
                        f"Latest session ({latest.id}, {local_time(latest.started_at, tz)}): "
                        "desired and measured angle (degrees)",
                        "h2",
                    ),
                    para("Dashed: desired; solid: measured.", "note"),
                    image(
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
                    local_time(r.measured_at, tz),
                    r.source,
                    *(
                        f"{degrees_cell(fl, 0)} / {degrees_cell(ex, 0)}"
                        for fl, ex in zip(r.flexion_rad, r.extension_rad, strict=False)
                    ),
                ]
            )
        story += [
            CondPageBreak(40 * mm),
            para("Range of motion assessments in the period (degrees)", "h2"),
            data_table(rows, numeric_from=2),
        ]
    story += _resistance_story(history, tz)
    story += _scales_story(history, tz)
    events = [(s.id, e) for s in history.sessions for e in s.events]
    story += [CondPageBreak(40 * mm), para("Safety events", "h2"), *_events_table(events, tz)]
    return build_pdf(story, "Progress report", patient.code, tz)


RESISTANCE_HEADER = (
    "Finger",
    "",
    "Measured",
    "Static part (N·m/rad)",
    "Velocity part (N·m·s/rad)",
    "Speed slow / fast (rad/s)",
)


def resistance_rows(history: TherapyHistory, tz: tzinfo) -> list[list[str]]:
    """Per finger measured in the period, its first and its newest resistance index (one
    row when it was measured once)."""
    rows = [list(RESISTANCE_HEADER)]
    for finger in FINGERS:
        measured = history.resistance_of(finger)
        if not measured:
            continue
        once = len(measured) == 1
        shown = {"only": measured[0]} if once else {"first": measured[0], "newest": measured[-1]}
        for which, r in shown.items():
            rows.append(
                [
                    finger,
                    which,
                    local_time(r.measured_at, tz),
                    f"{r.stiffness_n_m_rad:.4f}",
                    f"{r.velocity_n_m_s_rad:.4f}",
                    f"{r.slow_rad_s:.2f} / {r.fast_rad_s:.2f}",
                ]
            )
    return rows


def _resistance_story(history: TherapyHistory, tz: tzinfo) -> list[Any]:
    """The resistance index the glove assessments measured in the period; nothing when
    none did."""
    if not history.resistance:
        return []
    return [
        CondPageBreak(40 * mm),
        para("Resistance index (glove; not a Modified Ashworth score)", "h2"),
        data_table(resistance_rows(history, tz), numeric_from=3),
        para(
            "What the glove needed to extend each finger at a slow and a fast speed (as "
            "measured), split into a static part (the finger's stiffness) and a "
            "velocity-dependent part (the spasticity indicator: it holds the damping every "
            "hand has, so what spasticity adds shows as its rise from one assessment to "
            "another, not as its value); the first and the newest of each finger in the "
            "period. A "
            "measured torque decomposition, not a clinician's grading: not a Modified "
            "Ashworth or Tardieu score, nor validated against either (docs/assessments.md).",
            "note",
        ),
    ]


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
        [local_time(e.assessed_at, tz), e.notes or "", *row]
        for e, row in zip(entries, shown, strict=True)
    ]
    chart = charts.score_trend_chart(
        {label: (when, series) for label, series in values}, y_label, y_max, y_labels
    )
    return [
        CondPageBreak(60 * mm),
        KeepTogether([para(escaped(SCALE_TITLES[name]), "h2"), image(chart)]),
        data_table(rows, numeric_from=2),
        *([para(escaped(note), "note")] if note else []),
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
            "fugl-meyer",
            fm,
            tz,
            [
                f"Wrist (0–{FUGL_MEYER_WRIST_MAX})",
                f"Hand (0–{FUGL_MEYER_HAND_MAX})",
                f"Total (0–{FUGL_MEYER_WRIST_MAX + FUGL_MEYER_HAND_MAX})",
            ],
            [("wrist", wrist), ("hand", hand), ("wrist and hand", total)],
            "points",
            FUGL_MEYER_WRIST_MAX + FUGL_MEYER_HAND_MAX,
            note="Each item 0 (cannot), 1 (partly) or 2 (fully); " + _change(total, "points"),
        )
    if arat := history.scale("arat"):
        total = [float(e.scores["total"]) for e in arat]
        story += _scale_section(
            "arat",
            arat,
            tz,
            [f"Total (0–{ARAT_MAX})"],
            [("total", total)],
            "points",
            ARAT_MAX,
            note=_change(total, "points"),
        )
    if bbt := history.scale("box-and-block"):
        affected = [float(e.scores["affected_blocks"]) for e in bbt]
        other = [float(e.scores["unaffected_blocks"]) for e in bbt]
        share = [f"{100 * a / o:.0f} %" if o else "–" for a, o in zip(affected, other, strict=True)]
        story += _scale_section(
            "box-and-block",
            bbt,
            tz,
            ["Affected hand (blocks in 60 s)", "Other hand (blocks in 60 s)", "Affected / other"],
            [("affected hand", affected), ("other hand", other)],
            "blocks in 60 s",
            max(10.0, *affected, *other),
            cells=[[f"{a:g}", f"{o:g}", p] for a, o, p in zip(affected, other, share, strict=True)],
            note="Affected hand, " + _change(affected, "blocks"),
        )
    if mas := history.scale("modified-ashworth"):
        grades = [[e.scores["fingers"][f] for e in mas] for f in MAS_FINGERS]
        story += _scale_section(
            "modified-ashworth",
            mas,
            tz,
            [f"{f} (grade)" for f in MAS_FINGERS],
            [
                (f, [None if g is None else float(MAS_GRADES.index(g)) for g in row])
                for f, row in zip(MAS_FINGERS, grades, strict=True)
            ],
            "grade",
            len(MAS_GRADES) - 1,
            MAS_GRADES,
            cells=[[g or "not tested" for g in row] for row in zip(*grades, strict=True)],
            note="Grades 0, 1, 1+, 2, 3, 4 of each finger's flexors, drawn evenly spaced: "
            "they are ranks, not distances.",
        )
    return story


__all__ = ["progress_report", "resistance_rows", "session_report", "statistics_rows"]

"""The reports' short summaries in plain language (the numbers behind them are
:mod:`backend.reports.analytics`'s).

Careful wording on purpose: the flexion a session *reached* is the angle the glove moved
the finger to, not the patient's own (active) range of motion, and a change over a few
sessions is described, never interpreted as recovery.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from backend.reports.analytics import finger_trends, trend_sessions
from backend.reports.history import SessionRecord, TherapyHistory, mean_known
from pamcore.parameters import FINGERS

SAME_FLEXION_DEG = 2.0
"""A change of reached flexion smaller than this is "about the same" (the flex sensors'
repeatability on a refitted glove is of this order)."""
SAME_ERROR_DEG = 0.5
"""A change of tracking error (RMSE) smaller than this is "about the same"."""


def deg(rad: float | None, decimals: int = 1) -> str:
    """An angle in degrees for people: ``57.3°``; an en dash when unknown."""
    if rad is None or not math.isfinite(rad):
        return "–"
    return f"{math.degrees(rad):.{decimals}f}°"


def duration(seconds: float | None) -> str:
    """``1 h 05 min``, ``12 min 30 s``, ``45 s``."""
    if seconds is None:
        return "–"
    s = round(seconds)
    h, rest = divmod(s, 3600)
    m, sec = divmod(rest, 60)
    if h:
        return f"{h} h {m:02d} min"
    if m:
        return f"{m} min {sec:02d} s" if m < 10 else f"{m} min"
    return f"{sec} s"


def _plural(n: int, word: str, plural: str | None = None) -> str:
    return f"{n} {word if n == 1 else plural or word + 's'}"


def _fingers_phrase(fingers: Sequence[str]) -> str:
    if tuple(fingers) == FINGERS:
        return "all five fingers"
    if len(fingers) == 1:
        return f"the {fingers[0]} finger" if fingers[0] != "thumb" else "the thumb"
    return "the " + ", ".join(fingers[:-1]) + f" and {fingers[-1]} fingers"


def events_phrase(events: int, latched: int) -> str:
    if events == 0:
        return "There were no safety events."
    if events == 1:
        stopped = (
            "it stopped the glove until a person reset it"
            if latched
            else ("it did not stop the glove")
        )
        return f"There was 1 safety event; {stopped}."
    if not latched:
        return f"There were {events} safety events, none of which stopped the glove."
    which = "each" if latched == events else f"{latched} of them"
    return f"There were {events} safety events; {which} stopped the glove until a person reset it."


def session_summary(s: SessionRecord) -> str:
    """A few sentences on one session."""
    if not s.ended:
        return (
            f"This session is still {s.status}. Its statistics appear once it has ended; "
            "the charts show the samples stored so far."
        )
    planned = s.planned_repetitions
    done = s.repetitions
    how = {
        "completed": "ran to the end",
        "aborted": "was stopped before the end",
        "faulted": "ended on a safety fault",
        "not_started": "never started (the glove or its source did not start)",
    }.get(s.status, f"ended {s.status}")
    parts = [
        f"The session {how} after {duration(s.duration_s)} and moved "
        f"{_fingers_phrase(s.fingers)} through "
        + (
            f"{done} of {_plural(planned, 'planned repetition')}."
            if planned
            else f"{_plural(done, 'repetition')}."
        )
    ]
    if s.active_s is not None:
        parts.append(
            f"The glove was tracking for {duration(s.active_s)} of it (start-up and pauses "
            "left out); the statistics are over that time."
        )
    reached = [r.reached_flexion_rad for r in s.exercised if r.reached_flexion_rad is not None]
    if reached:
        low, high = min(reached), max(reached)
        span = deg(low) if deg(low) == deg(high) else f"{deg(low)} to {deg(high)}"
        peaks = sorted(s.finger_peaks_rad.values())
        planned_peak = ""
        if peaks and deg(peaks[0]) != deg(peaks[-1]):
            planned_peak = f" (planned peaks {deg(peaks[0])} to {deg(peaks[-1])})"
        elif peaks:
            planned_peak = f" (planned peak {deg(peaks[0])})"
        parts.append(f"The glove moved the fingers to {span} of flexion{planned_peak}.")
    rmse = [(r.rmse_rad, r.finger) for r in s.exercised if r.rmse_rad is not None]
    if rmse:
        worst = max(rmse)
        parts.append(
            f"It followed the planned movement with an RMS error of {deg(s.mean_rmse_rad)} "
            f"on average (largest on the {worst[1]}: {deg(worst[0])})."
        )
    elif not s.statistics or all(r.samples == 0 for r in s.statistics):
        parts.append("No samples were stored, so there are no statistics.")
    if s.active_repetitions:
        parts.append(active_phrase(s))
    parts.append(events_phrase(len(s.events), sum(e.latched for e in s.events)))
    return " ".join(parts)


def active_phrase(s: SessionRecord) -> str:
    """An active session's repetitions and its assistance, first to last (``docs/active.md``)."""
    reps = s.active_repetitions
    ok = sum(r.success for r in reps)
    by_glove = sum(r.initiated_by == "glove" for r in reps)
    started = (
        f"; the glove started {by_glove} of them (no intention within the wait)" if by_glove else ""
    )
    return (
        f"In active training {_plural(len(reps), 'repetition')} were scored and {ok} reached "
        f"the target with every finger{started}. The assistance level went from "
        f"{reps[0].assistance:.0%} in the first to {reps[-1].assistance:.0%} in the last."
    )


def _change(change_deg: float, same: float, up: str, down: str, flat: str) -> str:
    if abs(change_deg) < same:
        return flat
    return up if change_deg > 0 else down


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]


def _trend_paragraphs(sessions: Sequence[SessionRecord], of_mode: str) -> list[str]:
    """What changed between the first and the last sessions of one mode (``of_mode``
    prefixes the sentences when the window has several)."""
    paragraphs: list[str] = []
    k = trend_sessions(len(sessions))
    if not k:
        return [_sentence(f"{of_mode}one session with statistics is too few to describe a change.")]
    trends = [t for t in finger_trends(sessions) if t.reached_change_rad is not None]
    changes = [math.degrees(t.reached_change_rad or 0.0) for t in trends]
    if changes:
        mean_change = sum(changes) / len(changes)
        early = mean_known([t.early_reached_rad for t in trends])
        late = mean_known([t.late_reached_rad for t in trends])
        most = max(trends, key=lambda t: abs(t.reached_change_rad or 0.0))
        compared = "the first and the last session"
        if k > 1:
            compared = f"the first {k} sessions and the last {k}"
        verb = _change(mean_change, SAME_FLEXION_DEG, "rose", "fell", "stayed about the same")
        text = (
            f"{of_mode}comparing {compared}, the flexion the glove reached {verb}: on average "
            f"from {deg(early)} to {deg(late)} ({mean_change:+.1f}°)"
        )
        most_change = math.degrees(most.reached_change_rad or 0.0)
        if abs(most_change) >= SAME_FLEXION_DEG and len(trends) > 1:
            text += f"; the {most.finger} changed most ({most_change:+.1f}°)"
        paragraphs.append(_sentence(text + "."))
    early_e = mean_known([t.early_rmse_rad for t in trends])
    late_e = mean_known([t.late_rmse_rad for t in trends])
    if early_e is not None and late_e is not None:
        change = math.degrees(late_e - early_e)
        how = _change(
            change, SAME_ERROR_DEG, "less closely than", "more closely than", "about as well as"
        )
        text = (
            f"{of_mode}the glove followed the planned movement {how} at the start "
            f"(RMS error {deg(early_e)} → {deg(late_e)})."
        )
        paragraphs.append(_sentence(text))
    return paragraphs


def progress_summary(history: TherapyHistory) -> list[str]:
    """The progress report's summary: a few short paragraphs."""
    a = history.adherence
    w = history.window
    span = f"{w.first_day:%d %b %Y} and {w.last_day:%d %b %Y}"
    if not history.sessions:
        text = f"No sessions were held between {span}."
        if a.scheduled:
            text += f" {_plural(a.scheduled, 'session was', 'sessions were')} scheduled."
        return [text]
    outcome = [f"{a.completed} completed"]
    if a.stopped_early:
        outcome.append(f"{a.stopped_early} stopped early")
    if a.in_progress:
        outcome.append(f"{a.in_progress} in progress")
    cycles = (
        f" and {_plural(a.repetitions, 'flexion-extension cycle')} in passive sessions"
        if a.planned_repetitions
        else ""
    )
    text = (
        f"Between {span}, {history.patient.code} had "
        f"{_plural(a.sessions, 'session')} ({', '.join(outcome)}): "
        f"{duration(a.minutes * 60)} of therapy on the glove (while it was tracking){cycles}."
    )
    if a.scheduled:
        text += f" {a.held} of {_plural(a.scheduled, 'scheduled session')} held."
    if a.ad_hoc:
        text += f" {_plural(a.ad_hoc, 'session was', 'sessions were')} ad hoc (not booked)."
    paragraphs = [text]
    modes = history.modes
    for mode in modes:
        sessions = [s for s in history.ended_sessions if s.mode == mode]
        of_mode = f"{mode} sessions: " if len(modes) > 1 else ""
        paragraphs += _trend_paragraphs(sessions, of_mode)
    events = [e for s in history.sessions for e in s.events]
    paragraphs.append(events_phrase(len(events), sum(e.latched for e in events)))
    paragraphs.append(
        "Reached flexion is the angle the glove moved each finger to during the sessions; "
        "it is not an assessment of the patient's own movement."
    )
    return paragraphs

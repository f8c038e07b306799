"""What reports and exports are made of: a patient's sessions in a time window, read from
the database once into plain frozen records.

No ORM object leaves this module, so rendering (PDF, FHIR) needs no database session and
can run in any thread. Angles are radians here, as stored; the renderers convert.

A report's window is a range of calendar days in a time zone (the clinic's), the last
day included: ``[start 00:00, end + 1 day 00:00)`` in that zone, compared in UTC.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, date, datetime, time, timedelta, tzinfo
from typing import Any, TypeVar

import numpy as np
from sqlalchemy import Engine, Select, func, select
from sqlalchemy.orm import InstrumentedAttribute, Session, selectinload

from backend.patients.schemas import ResistanceOut
from backend.sessions.schemas import FingerStatisticOut, SafetyEventOut
from backend.storage.codec import SampleBlock, decode
from backend.storage.models import (
    ActiveRepetition,
    Booking,
    ClinicalScaleRecord,
    Patient,
    RangeOfMotionRecord,
    ResistanceRecord,
    SafetyEventRecord,
    SampleChunk,
    SessionRun,
    Station,
    User,
)
from backend.storage.models import SessionRecord as ClinicalRecordRow
from backend.storage.recorder import LIVE_STATUSES, NOT_STARTED
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS

STOPPED_EARLY = ("aborted", "faulted")
"""End statuses of a session that did not run all its repetitions."""

MAX_WINDOW_DAYS = 2 * 366
"""The longest report window, days: two years of therapy."""
_FIRST_DAY = date(1, 1, 2)
_LAST_DAY = date(9999, 12, 30)
"""Days a window may start or end on: a day further out has no midnight in UTC that the
databases can store in every time zone."""


class WindowError(ValueError):
    """A window whose start is after its end."""


@dataclass(frozen=True)
class Window:
    """Calendar days ``first_day``..``last_day`` (both included) in ``tz``."""

    first_day: date
    last_day: date
    tz: tzinfo

    @property
    def start_at(self) -> datetime:
        """The first day's midnight, UTC."""
        return _midnight(self.first_day, self.tz)

    @property
    def end_at(self) -> datetime:
        """The midnight after the last day, UTC (excluded)."""
        return _midnight(self.last_day + timedelta(days=1), self.tz)

    @property
    def days(self) -> int:
        return (self.last_day - self.first_day).days + 1


def _midnight(day: date, tz: tzinfo) -> datetime:
    return datetime.combine(day, time.min, tzinfo=tz).astimezone(UTC)


def report_window(
    db: Session,
    patient_id: int,
    start: date | None,
    end: date | None,
    tz: tzinfo,
    today: date | None = None,
) -> Window:
    """The window of a report: ``start`` and ``end`` as given, else from the patient's
    first session (or ``end``) to today in ``tz``.

    By default at most :data:`MAX_WINDOW_DAYS`, the newest; a longer one asked for is
    refused (a report over decades held a worker for seconds).

    Raises:
        WindowError: ``start`` after ``end``, or more than :data:`MAX_WINDOW_DAYS` days.
    """
    end = min(end or today or datetime.now(tz).date(), _LAST_DAY)
    longest = timedelta(days=MAX_WINDOW_DAYS - 1)
    if start is None:
        first = db.scalar(
            select(func.min(SessionRun.started_at))
            .where(SessionRun.patient_id == patient_id)
            .where(SessionRun.status != NOT_STARTED, SessionRun.mode.in_(THERAPY_MODES))
        )
        start = min(end, first.astimezone(tz).date()) if first is not None else end
        start = max(start, end - longest) if end - _FIRST_DAY > longest else start
    start = max(start, _FIRST_DAY)
    if start > end:
        raise WindowError(f"start {start.isoformat()} is after end {end.isoformat()}")
    if end - start > longest:
        raise WindowError(
            f"a report covers at most {MAX_WINDOW_DAYS} days; {start.isoformat()} to "
            f"{end.isoformat()} is {(end - start).days + 1}"
        )
    return Window(start, end, tz)


THERAPY_MODES = ("passive", "mirror", "active")
"""The modes that are therapy: the reports' sessions, minutes and adherence, and FHIR's
Procedures. An identification or an assessment session measures the hand; what it found
is reported as what it is (range-of-motion records, the resistance index), not as a
session of therapy."""


# -- records ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ClinicalNote:
    """What the therapist recorded about a session (``PUT /sessions/{id}/record``)."""

    notes: str
    pain_before_nrs: int | None
    """The patient's pain before the session, 0 (none) to 10 (worst), numeric rating scale."""
    pain_after_nrs: int | None
    recorded_at: datetime
    recorded_by: str
    """The full name of who recorded it last ("–" once the account is deleted)."""

    @property
    def empty(self) -> bool:
        return not self.notes and self.pain_before_nrs is None and self.pain_after_nrs is None

    @property
    def pain_text(self) -> str:
        """ "3 → 1 (0–10)", with "–" for a score not given; "" when neither was."""
        if self.pain_before_nrs is None and self.pain_after_nrs is None:
            return ""
        before, after = (
            "–" if v is None else str(v) for v in (self.pain_before_nrs, self.pain_after_nrs)
        )
        return f"{before} → {after} (0–10)"


@dataclass(frozen=True)
class SessionRecord:
    """One session with its statistics (empty until it ends), safety events, and the
    therapist's record of it."""

    id: int
    status: str
    mode: str
    controller: str
    started_at: datetime
    ended_at: datetime | None
    end_reason: str
    active_s: float | None
    """Time the glove was tracking, s (the statistics' time); ``None`` until it ends."""
    settings: dict[str, Any] = field(hash=False)
    therapist: str
    therapist_id: int | None
    """The account that started the session (``None``: deleted since)."""
    station_id: int | None
    station: str
    booking_id: int | None
    statistics: tuple[FingerStatisticOut, ...]
    """In :data:`~pamcore.parameters.FINGERS` order; empty while the session runs."""
    events: tuple[SafetyEventOut, ...]
    clinical: ClinicalNote | None = None
    """``None`` when nothing was recorded."""
    active_repetitions: tuple[ActiveRep, ...] = ()
    """An active session's scored repetitions, in order (``docs/active.md``)."""

    @property
    def parameters(self) -> dict[str, Any]:
        params = self.settings.get("parameters")
        return params if isinstance(params, dict) else {}

    @property
    def controller_settings(self) -> dict[str, Any]:
        ctrl = self.settings.get("controller")
        return ctrl if isinstance(ctrl, dict) else {}

    @property
    def fingers(self) -> tuple[str, ...]:
        """The fingers the session moved (all five unless the parameters chose some)."""
        chosen = self.parameters.get("fingers")
        if not isinstance(chosen, list):
            return FINGERS
        return tuple(f for f in FINGERS if f in chosen)

    @property
    def planned_repetitions(self) -> int | None:
        """Passive sessions plan their cycles; a mirror session follows the healthy hand
        and has no plan (an active session's are its scored repetitions, apart)."""
        value = self.parameters.get("repetitions")
        return value if self.mode == "passive" and isinstance(value, int) else None

    @property
    def peak_rad(self) -> float | None:
        value = self.parameters.get("peak_rad")
        return float(value) if isinstance(value, int | float) else None

    @property
    def finger_peaks_rad(self) -> dict[str, float]:
        """The peak of each finger moved (its own, else ``peak_rad``), rad; empty when the
        session had no peak (mirror mode)."""
        common = self.peak_rad
        given = self.parameters.get("finger_peaks_rad")
        own = given if isinstance(given, dict) else {}
        if common is None:
            return {}
        return {
            f: float(own[f]) if isinstance(own.get(f), int | float) else common
            for f in self.fingers
        }

    @property
    def period_s(self) -> float | None:
        value = self.parameters.get("period_s")
        return float(value) if isinstance(value, int | float) else None

    @property
    def ended(self) -> bool:
        return self.status not in LIVE_STATUSES

    @property
    def duration_s(self) -> float | None:
        if self.ended_at is None:
            return None
        return (self.ended_at - self.started_at).total_seconds()

    def result(self, finger: str) -> FingerStatisticOut | None:
        return next((r for r in self.statistics if r.finger == finger), None)

    @property
    def exercised(self) -> tuple[FingerStatisticOut, ...]:
        """Statistics of the fingers the session moved."""
        return tuple(r for r in self.statistics if r.finger in self.fingers)

    @property
    def repetitions(self) -> int:
        """Flexion-extension cycles done: the median over the moved fingers (the lower one of
        an even count). The fingers move together, so neither one that could not follow nor
        one whose ringing counted an extra cycle decides the count."""
        counts = [r.repetitions for r in self.exercised]
        return statistics.median_low(counts) if counts else 0

    @property
    def mean_rmse_rad(self) -> float | None:
        return mean_known(r.rmse_rad for r in self.exercised)

    @property
    def mean_reached_rad(self) -> float | None:
        return mean_known(r.reached_flexion_rad for r in self.exercised)


def mean_known(values: Iterable[float | None]) -> float | None:
    """The mean of the known (not None, finite) values; None when there is none."""
    known = [v for v in values if v is not None and math.isfinite(v)]
    return sum(known) / len(known) if known else None


@dataclass(frozen=True)
class ActiveRep:
    """One scored repetition of an active session, over its trained fingers."""

    repetition: int
    assistance: float
    """The mean assistance level over the fingers, 0-1."""
    success: bool
    """Every finger reached the target."""
    initiated_by: str


@dataclass(frozen=True)
class RangeRecord:
    """A measured range of motion (an assessment), rad per finger."""

    measured_at: datetime
    flexion_rad: tuple[float, ...]
    extension_rad: tuple[float, ...]
    source: str


@dataclass(frozen=True)
class ScaleRecord:
    """A clinical scale the therapist entered (``backend.scales``), its scores as stored:
    the Fugl-Meyer parts' items, the ARAT total, each hand's blocks, each finger's grade."""

    id: int
    scale: str
    assessed_at: datetime
    scores: dict[str, Any] = field(hash=False)
    notes: str | None


@dataclass(frozen=True)
class BookingRecord:
    id: int
    starts_at: datetime
    status: str


@dataclass(frozen=True)
class PatientRecord:
    id: int
    code: str
    affected_side: str
    therapists: tuple[str, ...]


@dataclass(frozen=True)
class Adherence:
    """Scheduled against held sessions, minutes of therapy and repetitions in a window."""

    scheduled: int
    """Bookings in the window that were not cancelled."""
    cancelled: int
    held: int
    """Scheduled bookings a session was started from (whatever its end)."""
    ad_hoc: int
    """Sessions started without a booking: counted apart, never as a held booking."""
    sessions: int
    """Sessions held (booked or ad hoc), whatever their end."""
    completed: int
    stopped_early: int
    """Aborted or faulted: ended before all repetitions."""
    in_progress: int
    minutes: float
    """Time the glove was tracking in the ended sessions (start-up and pauses left out)."""
    repetitions: int
    """Cycles done in the ended passive sessions (a mirror session has no plan to meet)."""
    planned_repetitions: int
    """Cycles the same passive sessions planned."""

    @property
    def held_share(self) -> float | None:
        """Scheduled bookings held (a session started from them), at most 1."""
        return self.held / self.scheduled if self.scheduled else None


@dataclass(frozen=True)
class TherapyHistory:
    """A patient's therapy in a window: sessions oldest first, assessments, bookings,
    clinical scales and resistance indices (oldest first)."""

    patient: PatientRecord
    window: Window
    sessions: tuple[SessionRecord, ...]
    ranges: tuple[RangeRecord, ...]
    bookings: tuple[BookingRecord, ...]
    scales: tuple[ScaleRecord, ...] = ()
    resistance: tuple[ResistanceOut, ...] = ()
    """Each finger's resistance index from the glove assessments (``docs/assessments.md``):
    not a Modified Ashworth score."""

    def scale(self, name: str) -> tuple[ScaleRecord, ...]:
        """The entries of one scale (``backend.scales.definitions.ScaleName``)."""
        return tuple(s for s in self.scales if s.scale == name)

    def resistance_of(self, finger: str) -> tuple[ResistanceOut, ...]:
        """One finger's resistance indices in the window, oldest first."""
        return tuple(r for r in self.resistance if r.finger == finger)

    @property
    def scheduled(self) -> tuple[BookingRecord, ...]:
        """Bookings in the window that were not cancelled."""
        return tuple(b for b in self.bookings if b.status != "cancelled")

    @property
    def ended_sessions(self) -> tuple[SessionRecord, ...]:
        """Sessions with statistics: the ones trends are drawn from."""
        return tuple(s for s in self.sessions if s.ended and s.statistics)

    @property
    def modes(self) -> tuple[str, ...]:
        """The modes of the sessions with statistics, in the order they first appear:
        trends compare sessions of one mode only (a mirror session's reach follows the
        healthy hand, a passive one's the plan)."""
        return tuple(dict.fromkeys(s.mode for s in self.ended_sessions))

    @property
    def adherence(self) -> Adherence:
        ended = [s for s in self.sessions if s.ended]
        passive = [s for s in ended if s.planned_repetitions is not None]
        started_from = {s.booking_id for s in self.sessions if s.booking_id is not None}
        return Adherence(
            scheduled=len(self.scheduled),
            cancelled=len(self.bookings) - len(self.scheduled),
            held=sum(b.id in started_from for b in self.scheduled),
            ad_hoc=sum(s.booking_id is None for s in self.sessions),
            sessions=len(self.sessions),
            completed=sum(s.status == "completed" for s in self.sessions),
            stopped_early=sum(s.status in STOPPED_EARLY for s in self.sessions),
            in_progress=len(self.sessions) - len(ended),
            minutes=sum((s.active_s or 0.0) for s in ended) / 60.0,
            repetitions=sum(s.repetitions for s in passive),
            planned_repetitions=sum(s.planned_repetitions or 0 for s in passive),
        )


# -- loading ---------------------------------------------------------------------------------


def patient_record(patient: Patient) -> PatientRecord:
    return PatientRecord(
        id=patient.id,
        code=patient.code,
        affected_side=patient.affected_side,
        therapists=tuple(sorted(t.full_name for t in patient.therapists)),
    )


def _records(db: Session, runs: Sequence[SessionRun]) -> list[SessionRecord]:
    """Records of ``runs`` (statistics loaded), with four queries for all of them."""
    if not runs:
        return []
    user_ids = {r.started_by_id for r in runs if r.started_by_id is not None}
    station_ids = {r.station_id for r in runs if r.station_id is not None}
    stations = dict(
        db.execute(select(Station.id, Station.name).where(Station.id.in_(station_ids))).all()
    )
    events: dict[int, list[SafetyEventOut]] = {r.id: [] for r in runs}
    rows = db.scalars(
        select(SafetyEventRecord)
        .where(SafetyEventRecord.run_id.in_(list(events)))
        .order_by(SafetyEventRecord.at, SafetyEventRecord.id)
    )
    for e in rows:
        events[e.run_id].append(SafetyEventOut.model_validate(e))
    clinical = {
        c.run_id: c
        for c in db.scalars(
            select(ClinicalRecordRow).where(ClinicalRecordRow.run_id.in_(list(events)))
        )
    }
    user_ids |= {c.updated_by_id for c in clinical.values() if c.updated_by_id is not None}
    names = dict(db.execute(select(User.id, User.full_name).where(User.id.in_(user_ids))).all())
    reps: dict[int, list[ActiveRepetition]] = {r.id: [] for r in runs}
    for a in db.scalars(
        select(ActiveRepetition)
        .where(ActiveRepetition.run_id.in_(list(reps)))
        .order_by(ActiveRepetition.repetition, ActiveRepetition.id)
    ):
        reps[a.run_id].append(a)
    order = {f: i for i, f in enumerate(FINGERS)}
    return [
        SessionRecord(
            id=r.id,
            status=r.status,
            mode=r.mode,
            controller=r.controller,
            started_at=r.started_at,
            ended_at=r.ended_at,
            end_reason=r.end_reason,
            active_s=r.active_s,
            settings=dict(r.settings or {}),
            therapist=names.get(r.started_by_id or -1, "–"),
            therapist_id=r.started_by_id if r.started_by_id in names else None,
            station_id=r.station_id,
            station=stations.get(r.station_id or -1, "–"),
            booking_id=r.booking_id,
            statistics=tuple(
                FingerStatisticOut.model_validate(s)
                for s in sorted(r.statistics, key=lambda s: order.get(s.finger, len(order)))
            ),
            events=tuple(events[r.id]),
            clinical=_clinical_note(clinical.get(r.id), names),
            active_repetitions=_active_reps(reps[r.id]),
        )
        for r in runs
    ]


def _clinical_note(row: ClinicalRecordRow | None, names: dict[int, str]) -> ClinicalNote | None:
    if row is None:
        return None
    note = ClinicalNote(
        notes=row.notes,
        pain_before_nrs=row.pain_before_nrs,
        pain_after_nrs=row.pain_after_nrs,
        recorded_at=row.updated_at,
        recorded_by=names.get(row.updated_by_id or -1, "–"),
    )
    return None if note.empty else note


def _active_reps(rows: Sequence[ActiveRepetition]) -> tuple[ActiveRep, ...]:
    by_rep: dict[int, list[ActiveRepetition]] = {}
    for a in rows:
        by_rep.setdefault(a.repetition, []).append(a)
    return tuple(
        ActiveRep(
            k,
            sum(a.assistance for a in fingers) / len(fingers),
            all(a.success for a in fingers),
            fingers[0].initiated_by,
        )
        for k, fingers in sorted(by_rep.items())
    )


def session_record(db: Session, run: SessionRun) -> SessionRecord:
    (record,) = _records(db, [run])
    return record


_Dated = TypeVar("_Dated", RangeOfMotionRecord, ClinicalScaleRecord, ResistanceRecord)


def _dated(
    model: type[_Dated], at: InstrumentedAttribute[datetime], patient: Patient, window: Window
) -> Select[_Dated]:
    """The patient's ``model`` rows whose ``at`` is in ``window``, oldest first."""
    return (
        select(model)
        .where(model.patient_id == patient.id)
        .where(at >= window.start_at, at < window.end_at)
        .order_by(at, model.id)
    )


def therapy_history(db: Session, patient: Patient, window: Window) -> TherapyHistory:
    """Everything the progress report and the exports show for ``patient`` in ``window``."""
    start_at, end_at = window.start_at, window.end_at
    runs = db.scalars(
        select(SessionRun)
        .where(SessionRun.patient_id == patient.id)
        .where(SessionRun.status != NOT_STARTED)  # failed starts are not sessions
        .where(SessionRun.mode.in_(THERAPY_MODES))  # nor are measurements
        .where(SessionRun.started_at >= start_at, SessionRun.started_at < end_at)
        .order_by(SessionRun.started_at, SessionRun.id)
        .options(selectinload(SessionRun.statistics))
    ).all()
    bookings = db.execute(
        select(Booking.id, Booking.starts_at, Booking.status)
        .where(Booking.patient_id == patient.id)
        .where(Booking.starts_at >= start_at, Booking.starts_at < end_at)
        .order_by(Booking.starts_at, Booking.id)
    ).all()
    ranges = db.scalars(
        _dated(RangeOfMotionRecord, RangeOfMotionRecord.measured_at, patient, window).where(
            RangeOfMotionRecord.confirmed_at.is_not(None)  # a measurement nobody confirmed
        )
    )
    scales = db.scalars(
        _dated(ClinicalScaleRecord, ClinicalScaleRecord.assessed_at, patient, window)
    )
    resistance = db.scalars(_dated(ResistanceRecord, ResistanceRecord.measured_at, patient, window))
    return TherapyHistory(
        patient=patient_record(patient),
        window=window,
        sessions=tuple(_records(db, runs)),
        ranges=tuple(
            RangeRecord(r.measured_at, tuple(r.flexion_rad), tuple(r.extension_rad), r.source)
            for r in ranges
        ),
        bookings=tuple(BookingRecord(*b) for b in bookings),
        scales=tuple(
            ScaleRecord(s.id, s.scale, s.assessed_at, dict(s.scores), s.notes) for s in scales
        ),
        resistance=tuple(ResistanceOut.model_validate(r, from_attributes=True) for r in resistance),
    )


@dataclass(frozen=True)
class AngleSeries:
    """A session's desired and measured angles, ``(n, 5)`` rad, at times ``(n,)`` s."""

    t_s: FloatArray
    desired_rad: FloatArray
    measured_rad: FloatArray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


CHUNKS_PER_QUERY = 32
"""Stored chunks (about a second each) fetched per query when reading a run's samples."""


def stored_blocks(engine: Engine, run_id: int) -> Iterator[SampleBlock]:
    """A run's stored chunks, decoded one at a time, in order; a batch of
    ``CHUNKS_PER_QUERY`` payloads in memory at most, never the whole session."""
    with Session(engine) as db:
        ids = list(
            db.scalars(
                select(SampleChunk.id)
                .where(SampleChunk.run_id == run_id)
                .order_by(SampleChunk.first_sequence)
            )
        )
        for first in range(0, len(ids), CHUNKS_PER_QUERY):
            batch = ids[first : first + CHUNKS_PER_QUERY]
            payloads = dict(
                db.execute(
                    select(SampleChunk.id, SampleChunk.payload).where(SampleChunk.id.in_(batch))
                ).all()
            )
            for chunk_id in batch:
                yield decode(payloads.pop(chunk_id))


def load_angles(engine: Engine, run_id: int) -> AngleSeries:
    """The angles of a run's stored samples, in order: what the reports plot. Only these
    two of the six channels are kept, a third of what
    :func:`~backend.storage.recorder.load_samples` would hold for a long session."""
    times: list[FloatArray] = []
    desired: list[FloatArray] = []
    measured: list[FloatArray] = []
    for block in stored_blocks(engine, run_id):
        times.append(block.t_s)
        desired.append(block.channels["desired_rad"])
        measured.append(block.channels["measured_rad"])
    if not times:
        empty = np.zeros((0, N_FINGERS))
        return AngleSeries(np.zeros(0), empty, empty)
    return AngleSeries(np.concatenate(times), np.concatenate(desired), np.concatenate(measured))

"""The database schema (SQLAlchemy 2 ORM). Migrations in ``migrations/`` create it.

One module for the whole schema, so one Alembic history describes it; the
domain packages (``backend.patients``, ``backend.scheduling``, …) hold the
logic. Times are stored in UTC and always come back timezone-aware, on SQLite
too. Angles are radians, lengths millimetres, pressures kPa.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Dialect,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


class UtcDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every database (SQLite forgets the zone)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime: pamdash stores only timezone-aware times")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def utcnow() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    type_annotation_map: ClassVar[dict[Any, Any]] = {datetime: UtcDateTime, dict[str, Any]: JSON}


class User(Base):
    """A person who logs in: an admin (users, stations) or a therapist (patients, sessions)."""

    __tablename__ = "app_user"

    id: Mapped[int] = mapped_column(primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    full_name: Mapped[str] = mapped_column(String(128))
    role: Mapped[str] = mapped_column(String(16))
    password_hash: Mapped[str] = mapped_column(String(256))
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    failed_logins: Mapped[int] = mapped_column(Integer, default=0)
    locked_until: Mapped[datetime | None] = mapped_column(default=None)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class AuthSession(Base):
    """A logged-in browser or API client; the token itself is never stored, only its hash."""

    __tablename__ = "auth_session"

    id: Mapped[int] = mapped_column(primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    csrf_token: Mapped[str] = mapped_column(String(64))
    user_id: Mapped[int] = mapped_column(ForeignKey("app_user.id", ondelete="CASCADE"), index=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    last_seen_at: Mapped[datetime] = mapped_column(default=utcnow)
    user: Mapped[User] = relationship()


class PatientAssignment(Base):
    """Which therapists may see a patient."""

    __tablename__ = "patient_assignment"

    patient_id: Mapped[int] = mapped_column(
        ForeignKey("patient.id", ondelete="CASCADE"), primary_key=True
    )
    user_id: Mapped[int] = mapped_column(
        ForeignKey("app_user.id", ondelete="CASCADE"), primary_key=True, index=True
    )


class Patient(Base):
    """A patient, by a pseudonymous code only: no name, no birth date."""

    __tablename__ = "patient"

    id: Mapped[int] = mapped_column(primary_key=True)
    code: Mapped[str] = mapped_column(String(32), unique=True)
    affected_side: Mapped[str] = mapped_column(String(8))
    finger_lengths_mm: Mapped[list[float]] = mapped_column(JSON)
    notes: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    therapists: Mapped[list[User]] = relationship(secondary="patient_assignment")
    ranges: Mapped[list[RangeOfMotionRecord]] = relationship(
        back_populates="patient",
        order_by="RangeOfMotionRecord.measured_at",
        cascade="all, delete-orphan",
    )
    calibrations: Mapped[list[CalibrationRecord]] = relationship(
        back_populates="patient",
        order_by="CalibrationRecord.recorded_at",
        cascade="all, delete-orphan",
    )


class RangeOfMotionRecord(Base):
    """A measured range of motion per finger (Table 2's columns), rad.

    Sessions are limited to the newest *confirmed* one. One entered by a person is confirmed
    as it is entered; one a glove assessment measured (``run_id``) waits, unconfirmed, until a
    therapist confirms it. A finger a measurement could not give is ``None`` in its lists
    (such a record cannot be confirmed).
    """

    __tablename__ = "range_of_motion"

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(
        ForeignKey("patient.id", ondelete="CASCADE"), index=True
    )
    measured_at: Mapped[datetime] = mapped_column(default=utcnow)
    flexion_rad: Mapped[list[float]] = mapped_column(JSON)
    extension_rad: Mapped[list[float]] = mapped_column(JSON)
    source: Mapped[str] = mapped_column(String(32), default="manual")
    confirmed_at: Mapped[datetime | None] = mapped_column(default=utcnow)
    confirmed_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("app_user.id", ondelete="SET NULL"), default=None
    )
    run_id: Mapped[int | None] = mapped_column(
        ForeignKey("session_run.id", ondelete="SET NULL"), default=None
    )
    """The assessment session that measured it; ``None`` for one entered by hand."""
    patient: Mapped[Patient] = relationship(back_populates="ranges")
    confirmed_by: Mapped[User | None] = relationship()


class ResistanceRecord(Base):
    """A finger's resistance index from a glove assessment (``pamcore.assessment``): not a
    Modified Ashworth score."""

    __tablename__ = "resistance_index"

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(
        ForeignKey("patient.id", ondelete="CASCADE"), index=True
    )
    run_id: Mapped[int | None] = mapped_column(
        ForeignKey("session_run.id", ondelete="SET NULL"), default=None
    )
    finger: Mapped[str] = mapped_column(String(8))
    measured_at: Mapped[datetime] = mapped_column(default=utcnow)
    method: Mapped[str] = mapped_column(String(32), default="glove-resistance")
    stiffness_n_m_rad: Mapped[float] = mapped_column(Float)
    velocity_n_m_s_rad: Mapped[float] = mapped_column(Float)
    slow_kpa: Mapped[float] = mapped_column(Float)
    fast_kpa: Mapped[float] = mapped_column(Float)
    slow_rad_s: Mapped[float] = mapped_column(Float)
    fast_rad_s: Mapped[float] = mapped_column(Float)


class CalibrationRecord(Base):
    """A flex-sensor calibration of a patient's glove fit (``hardware.calibration``)."""

    __tablename__ = "calibration"

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(
        ForeignKey("patient.id", ondelete="CASCADE"), index=True
    )
    recorded_at: Mapped[datetime] = mapped_column(default=utcnow)
    calibration: Mapped[dict[str, Any]] = mapped_column(JSON)
    patient: Mapped[Patient] = relationship(back_populates="calibrations")


class Station(Base):
    """A glove station: which driver (``hardware.config``), and where it stands."""

    __tablename__ = "station"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    location: Mapped[str] = mapped_column(String(128), default="")
    driver: Mapped[dict[str, Any]] = mapped_column(JSON)
    active: Mapped[bool] = mapped_column(Boolean, default=True)


class TherapyPlan(Base):
    """What a patient is prescribed: a mode, its parameters, sessions per week."""

    __tablename__ = "therapy_plan"

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(
        ForeignKey("patient.id", ondelete="CASCADE"), index=True
    )
    title: Mapped[str] = mapped_column(String(128))
    mode: Mapped[str] = mapped_column(String(16))
    parameters: Mapped[dict[str, Any]] = mapped_column(JSON)
    sessions_per_week: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Booking(Base):
    """A scheduled session: a patient on a station for a time slot."""

    __tablename__ = "booking"
    __table_args__ = (
        Index("ix_booking_station_time", "station_id", "starts_at"),
        Index("ix_booking_patient_time", "patient_id", "starts_at"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patient.id", ondelete="CASCADE"))
    station_id: Mapped[int] = mapped_column(ForeignKey("station.id", ondelete="CASCADE"))
    plan_id: Mapped[int | None] = mapped_column(
        ForeignKey("therapy_plan.id", ondelete="SET NULL"), default=None
    )
    starts_at: Mapped[datetime] = mapped_column()
    ends_at: Mapped[datetime] = mapped_column()
    mode: Mapped[str] = mapped_column(String(16))
    parameters: Mapped[dict[str, Any]] = mapped_column(JSON)
    status: Mapped[str] = mapped_column(String(16), default="booked")
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("app_user.id", ondelete="SET NULL"), default=None
    )


class SessionRun(Base):
    """One run of the control loop on a glove."""

    __tablename__ = "session_run"

    id: Mapped[int] = mapped_column(primary_key=True)
    mode: Mapped[str] = mapped_column(String(16))
    controller: Mapped[str] = mapped_column(String(32))
    status: Mapped[str] = mapped_column(String(16), default="running")
    started_at: Mapped[datetime] = mapped_column()
    ended_at: Mapped[datetime | None] = mapped_column(default=None)
    patient_id: Mapped[int | None] = mapped_column(
        ForeignKey("patient.id", ondelete="CASCADE"), index=True, default=None
    )
    station_id: Mapped[int | None] = mapped_column(
        ForeignKey("station.id", ondelete="SET NULL"), default=None
    )
    booking_id: Mapped[int | None] = mapped_column(
        ForeignKey("booking.id", ondelete="SET NULL"), default=None
    )
    started_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("app_user.id", ondelete="SET NULL"), default=None
    )
    settings: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    """Mode parameters and controller settings, as requested."""
    hand_model: Mapped[dict[str, Any] | None] = mapped_column(JSON, default=None)
    """The hand as identified at the start, or as reused from an earlier session
    (:meth:`pamcore.hand_model.HandModel.to_json`); ``None``: the controller's nominal."""
    server_id: Mapped[str | None] = mapped_column(String(128), default=None)
    """The server that ran it (``Settings.server_id``); ``None`` for runs from before 0005."""
    end_reason: Mapped[str] = mapped_column(Text, default="")
    active_s: Mapped[float | None] = mapped_column(Float, default=None)
    """Time the glove was tracking (running, supervisor armed), s; set when the run ends.
    The wall time from ``started_at`` to ``ended_at`` also holds start-up and pauses."""
    chunks: Mapped[list[SampleChunk]] = relationship(
        back_populates="run", order_by="SampleChunk.first_sequence", cascade="all, delete-orphan"
    )
    statistics: Mapped[list[FingerStatistic]] = relationship(
        back_populates="run", cascade="all, delete-orphan"
    )


class SampleChunk(Base):
    """Up to a second or so of a run's samples, compressed (``backend.storage.codec``)."""

    __tablename__ = "sample_chunk"
    __table_args__ = (UniqueConstraint("run_id", "first_sequence"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(
        ForeignKey("session_run.id", ondelete="CASCADE"), index=True
    )
    first_sequence: Mapped[int] = mapped_column(Integer)
    count: Mapped[int] = mapped_column(Integer)
    t_first_s: Mapped[float] = mapped_column(Float)
    t_last_s: Mapped[float] = mapped_column(Float)
    payload: Mapped[bytes] = mapped_column(LargeBinary)
    run: Mapped[SessionRun] = relationship(back_populates="chunks")


class FingerStatistic(Base):
    """One finger's tracking statistics over a finished (or aborted) run, as Table 3."""

    __tablename__ = "finger_statistic"
    __table_args__ = (UniqueConstraint("run_id", "finger"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(
        ForeignKey("session_run.id", ondelete="CASCADE"), index=True
    )
    finger: Mapped[str] = mapped_column(String(8))
    samples: Mapped[int] = mapped_column(Integer)
    max_error_rad: Mapped[float | None] = mapped_column(Float)
    mean_error_rad: Mapped[float | None] = mapped_column(Float)
    rmse_rad: Mapped[float | None] = mapped_column(Float)
    reached_flexion_rad: Mapped[float | None] = mapped_column(Float)
    repetitions: Mapped[int] = mapped_column(Integer, default=0)
    run: Mapped[SessionRun] = relationship(back_populates="statistics")


class SafetyEventRecord(Base):
    """A safety alarm of a run, or a server decision about it (pause, stop), as it happened."""

    __tablename__ = "safety_event"

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(
        ForeignKey("session_run.id", ondelete="CASCADE"), index=True
    )
    at: Mapped[datetime] = mapped_column(default=utcnow)
    alarm: Mapped[str] = mapped_column(String(32))
    priority: Mapped[str] = mapped_column(String(8))
    message: Mapped[str] = mapped_column(Text)
    finger: Mapped[str | None] = mapped_column(String(8), default=None)
    latched: Mapped[bool] = mapped_column(Boolean, default=False)


class AuditEntry(Base):
    """Who read or changed what, when: every access to patient data, every change."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(primary_key=True)
    at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    user_id: Mapped[int | None] = mapped_column(
        ForeignKey("app_user.id", ondelete="SET NULL"), default=None
    )
    username: Mapped[str] = mapped_column(String(64))
    action: Mapped[str] = mapped_column(String(16))
    resource: Mapped[str] = mapped_column(String(64))
    patient_id: Mapped[int | None] = mapped_column(Integer, index=True, default=None)
    detail: Mapped[str] = mapped_column(Text, default="")


class TakeRecord(Base):
    """A recording of a patient's healthy hand (mirror mode): five angles over time.

    The angles are stored compressed (``backend.mirror.service``), with what the
    import found wrong (``bad``) and did (``notes``).
    """

    __tablename__ = "take"

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(
        ForeignKey("patient.id", ondelete="CASCADE"), index=True
    )
    name: Mapped[str] = mapped_column(String(128))
    source: Mapped[str] = mapped_column(String(256))
    rate_hz: Mapped[float] = mapped_column(Float)
    frames: Mapped[int] = mapped_column(Integer)
    duration_s: Mapped[float] = mapped_column(Float)
    bad: Mapped[list[str]] = mapped_column(JSON)
    notes: Mapped[list[str]] = mapped_column(JSON)
    noise: Mapped[dict[str, Any] | None] = mapped_column(JSON, default=None)
    """``{"marker_mm": {marker: mm}, "angle_rad": {finger: rad}}``: the estimated marker
    noise and what it does to the angles (``hardware.takes.noise_rms``); ``None`` for
    angle takes and takes from before 0008."""
    payload: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("app_user.id", ondelete="SET NULL"), default=None
    )


class SessionRecord(Base):
    """What the therapist records about a session, beside what the glove recorded:
    notes, and the patient's pain on the 0-10 numeric rating scale before and after."""

    __tablename__ = "session_record"

    run_id: Mapped[int] = mapped_column(
        ForeignKey("session_run.id", ondelete="CASCADE"), primary_key=True
    )
    notes: Mapped[str] = mapped_column(Text, default="")
    pain_before_nrs: Mapped[int | None] = mapped_column(Integer, default=None)
    pain_after_nrs: Mapped[int | None] = mapped_column(Integer, default=None)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("app_user.id", ondelete="SET NULL"), default=None
    )


class MarkerSetRecord(Base):
    """A lab's marker names (``pamcore.mirror.MarkerSet``), uploaded by an admin as TOML,
    chosen by name when a take is uploaded."""

    __tablename__ = "marker_set"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    definition: Mapped[dict[str, Any]] = mapped_column(JSON)
    """``{"wrist": …, "fingers": {finger: [MCP, PIP, DIP]}}``, validated."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    created_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("app_user.id", ondelete="SET NULL"), default=None
    )


class ClinicalScaleRecord(Base):
    """A clinical scale the therapist assessed and entered (``backend.scales``): the
    scale's name and its scores as the API took them (``scores``: the items of the
    Fugl-Meyer parts, the ARAT total, the blocks of each hand, the Ashworth grade of
    each finger)."""

    __tablename__ = "clinical_scale"
    __table_args__ = (Index("ix_clinical_scale_patient_time", "patient_id", "assessed_at"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patient.id", ondelete="CASCADE"))
    scale: Mapped[str] = mapped_column(String(32))
    assessed_at: Mapped[datetime] = mapped_column()
    scores: Mapped[dict[str, Any]] = mapped_column(JSON)
    notes: Mapped[str | None] = mapped_column(Text, default=None)
    entered_at: Mapped[datetime] = mapped_column(default=utcnow)
    entered_by_id: Mapped[int | None] = mapped_column(
        ForeignKey("app_user.id", ondelete="SET NULL"), default=None
    )


class ActiveRepetition(Base):
    """One finger in one scored repetition of an active session (``docs/active.md``): the
    assistance level it had, what it reached by the deadline, and the level it leads to."""

    __tablename__ = "active_repetition"
    __table_args__ = (UniqueConstraint("run_id", "repetition", "finger"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(
        ForeignKey("session_run.id", ondelete="CASCADE"), index=True
    )
    repetition: Mapped[int] = mapped_column(Integer)
    """1-based, in the order of the session."""
    finger: Mapped[str] = mapped_column(String(8))
    assistance: Mapped[float] = mapped_column(Float)
    """The share of the tracking command the glove applied in the movement, 0-1."""
    next_assistance: Mapped[float] = mapped_column(Float)
    target_rad: Mapped[float] = mapped_column(Float)
    reached_rad: Mapped[float | None] = mapped_column(Float)
    shortfall: Mapped[float] = mapped_column(Float)
    """What was missing of the movement at its deadline, 0-1."""
    success: Mapped[bool] = mapped_column(Boolean)
    initiated_by: Mapped[str] = mapped_column(String(8))
    """``patient`` (intention seen) or ``glove`` (none within the wait: the glove started)."""
    t_s: Mapped[float] = mapped_column(Float)
    """Session time of the movement's deadline, s."""

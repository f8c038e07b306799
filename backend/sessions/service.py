"""Starting sessions: from a booking or ad hoc, within the patient's range, one per station.

:class:`SessionRegistry` knows the live :class:`~backend.sessions.runner.SessionRunner`
of each station. A start builds the loop from the station's driver, the
patient's newest range of motion (the supervisor's limits) and the mode's
parameters, and refuses a peak beyond the patient's range.
"""

from __future__ import annotations

import asyncio
import math
import threading
from collections.abc import Callable
from dataclasses import replace
from typing import Any, Literal, cast

import numpy as np
from pydantic import BaseModel, TypeAdapter
from sqlalchemy import Engine, select
from sqlalchemy.orm import Session

from backend.api.access import StreamAccess, may_see_live, only_visible, stream_access
from backend.assessments.service import assessment_spec, patient_range, store_outcome
from backend.audit import audit, audit_entry
from backend.errors import ConflictError, InvalidFieldError, NotAllowedError, NotFoundError
from backend.mirror.service import playback
from backend.sessions.active import active_spec
from backend.sessions.runner import IllegalTransitionError, SessionRunner
from backend.sessions.schemas import (
    ActiveParameters,
    ControllerSettings,
    Finger,
    IdentificationParameters,
    LslSource,
    MirrorParameters,
    ModeParameters,
    PassiveParameters,
    SessionRecordIn,
    SessionRecordOut,
    SessionStart,
    TakeSource,
)
from backend.sessions.stop_line import LineConfig, StopLine
from backend.settings import Settings
from backend.storage.models import (
    ActiveRepetition,
    Booking,
    Patient,
    SafetyEventRecord,
    SessionRecord,
    SessionRun,
    Station,
    TakeRecord,
    User,
    utcnow,
)
from backend.storage.recorder import LIVE_STATUSES, NOT_STARTED, finish_run, start_run
from backend.storage.rows import stored
from backend.telemetry.channel import TelemetryChannel
from hardware.config import load_driver_config
from hardware.errors import HardwareError
from hardware.identification import ExcitationProtocol
from hardware.loop import LoopSample
from hardware.mirror import GloveSourceSpec, LslSourceSpec, MirrorSpec
from hardware.process import LoopSpec
from hardware.safety import SafetyLimits
from pamcore.controllers import ControllerSetup
from pamcore.hand_model import HAND_MODEL_CONTROLLERS, TARGET_FRACTION, HandModel, with_hand_model
from pamcore.identification import identification_commands
from pamcore.mirror import MirrorMapping
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory, Trajectory

Dependency = Literal["patient_id", "station_id", "booking_id", "started_by_id", "take_id"]
"""What a live session depends on: while it runs, none of these rows may go."""

LOOP_PERIOD_S = 0.01
"""The paper's 100 Hz control rate."""


def refuse_beyond_range(patient: Patient, params: BaseModel) -> None:
    """A 422 naming the first finger whose planned peak (an active session's target) is
    beyond the patient's newest range, in radians and degrees (the dashboard shows
    degrees), and the field it came from (the finger's own peak, the common one, the
    target). Checked when a session is booked or planned and again when it starts (the
    range may have been measured since)."""
    if not isinstance(params, PassiveParameters | ActiveParameters):
        return  # a mirror session's setpoint is mapped into the range by construction
    flexion, _ = patient_range(patient)
    own = params.finger_peaks_rad or {} if isinstance(params, PassiveParameters) else {}
    for name in params.fingers:
        limit = float(flexion[FINGERS.index(name)])
        if isinstance(params, PassiveParameters):
            peak = params.peak_of(name)
            field = f"finger_peaks_rad.{name}" if name in own else "peak_rad"
        else:
            peak, field = params.target_rad, "target_rad"
        if peak > limit:
            raise InvalidFieldError(
                f"parameters.{field}",
                f"{name}: {peak:.3f} rad ({math.degrees(peak):.1f}°) is beyond "
                f"the {name}'s measured flexion range of {limit:.3f} rad "
                f"({math.degrees(limit):.1f}°)",
            )


def _controller_setup(
    controller: ControllerSettings,
    trajectory: Trajectory,
    flexion: FloatArray,
    extension: FloatArray,
) -> ControllerSetup:
    """The controller's setup for a session: the paper twin's model, RBF centres over
    ``trajectory``, the patient's range."""
    return ControllerSetup(
        pam_model(PlantConfig.paper_twin()),
        desired_samples(trajectory, LOOP_PERIOD_S),
        nodes=controller.nodes,
        seed=controller.seed,
        flexion_rad=flexion,
        extension_rad=extension,
    )


def passive_spec(
    driver: dict[str, Any],
    patient: Patient,
    params: PassiveParameters,
    controller: ControllerSettings,
) -> LoopSpec:
    """The loop of a passive session, or a 422 naming what is out of range."""
    refuse_beyond_range(patient, params)
    flexion, extension = patient_range(patient)
    peak = np.array([params.peak_of(cast(Finger, name)) for name in FINGERS])
    if params.hold_peak_s + params.hold_rest_s >= params.period_s:
        raise InvalidFieldError(
            "parameters.period_s", "must be longer than hold_peak_s + hold_rest_s"
        )
    trajectory = PassiveTrajectory(
        peak_rad=peak,
        period_s=params.period_s,
        hold_peak_s=params.hold_peak_s,
        hold_rest_s=params.hold_rest_s,
        repetitions=params.repetitions,
    )
    setup = _controller_setup(controller, trajectory, flexion, extension)
    limits = SafetyLimits(flexion_limit_rad=flexion, extension_limit_rad=extension)
    return LoopSpec(
        load_driver_config(driver),
        controller.name,
        setup,
        trajectory,
        limits,
        LOOP_PERIOD_S,
        duration_s=trajectory.duration_s,
    )


def store_assessment(db: Session, runner: SessionRunner, result: Any) -> None:
    store_outcome(db, runner.run_id, runner.patient_id, result)


OPEN_LOOP = "open-loop"
"""What a protocol session stores as its controller: the protocol commands the pressures."""


def identification_spec(
    driver: dict[str, Any], patient: Patient, params: IdentificationParameters
) -> LoopSpec:
    """The identification protocol on the station's glove, open loop, through the supervisor
    with the patient's range as its limits (it holds a finger at the edge of the range)."""
    flexion, extension = patient_range(patient)
    schedule = identification_commands(
        params.max_a_kpa, params.max_b_kpa, LOOP_PERIOD_S, params.seed
    )
    limits = SafetyLimits(flexion_limit_rad=flexion, extension_limit_rad=extension)
    return LoopSpec(
        load_driver_config(driver),
        OPEN_LOOP,
        None,
        None,
        limits,
        LOOP_PERIOD_S,
        protocol=ExcitationProtocol(schedule),
    )


MIRROR_RANGE_FRACTION = 0.9
"""The healthy hand's full range maps onto this much of the affected hand's measured
range: a setpoint at the very edge would leave no room for overshoot before the
supervisor's hard limit (the edge plus 0.15 rad) trips."""
DEFAULT_HEALTHY_FLEXION_RAD = 2.5
"""A healthy fist by the marker angle (MCP + PIP flexion), when not calibrated."""
DEFAULT_HEALTHY_EXTENSION_RAD = 0.3


def mirror_spec(
    db: Session,
    station: Station,
    patient: Patient,
    params: MirrorParameters,
    controller: ControllerSettings,
    registry: SessionRegistry,
) -> LoopSpec:
    """The loop of a mirror session: a take played back, or a live source followed."""
    flexion, extension = patient_range(patient)
    limits = SafetyLimits(flexion_limit_rad=flexion, extension_limit_rad=extension)
    healthy_side = "left" if patient.affected_side == "right" else "right"
    source = params.source
    if isinstance(source, TakeSource):
        take = db.get(TakeRecord, source.take_id)
        if take is None or take.patient_id != patient.id:
            raise InvalidFieldError(
                "parameters.source.take_id",
                f"take {source.take_id} is not one of this patient's takes",
            )
        trajectory: Trajectory = playback(
            take,
            healthy_side,
            flexion * MIRROR_RANGE_FRACTION,
            extension * MIRROR_RANGE_FRACTION,
            params.cutoff_hz,
        )
        duration = trajectory.duration_s  # type: ignore[attr-defined]
        mirror = None
    else:
        # The RBF centres cover the affected hand's range, as a passive session's would.
        trajectory = PassiveTrajectory(peak_rad=flexion * 0.9, period_s=10.0)
        duration = params.duration_s
        live: LslSourceSpec | GloveSourceSpec
        if isinstance(source, LslSource):
            if source.name is None and source.stream_type is None:
                raise InvalidFieldError("parameters.source.name", "give the stream's name or type")
            live = LslSourceSpec(name=source.name, stream_type=source.stream_type)
        else:
            other = stored(db, Station, source.station_id, "station")
            if other.id == station.id or registry.on_station(other.id) is not None:
                raise ConflictError(f"station {other.id}'s glove is in use", station_id=other.id)
            live = GloveSourceSpec(load_driver_config(other.driver))
        mapping = MirrorMapping(
            np.asarray(params.healthy_flexion_rad or [DEFAULT_HEALTHY_FLEXION_RAD] * N_FINGERS),
            np.asarray(params.healthy_extension_rad or [DEFAULT_HEALTHY_EXTENSION_RAD] * N_FINGERS),
            flexion * MIRROR_RANGE_FRACTION,
            extension * MIRROR_RANGE_FRACTION,
        )
        mirror = MirrorSpec(live, mapping, cutoff_hz=params.cutoff_hz)
    setup = _controller_setup(controller, trajectory, flexion, extension)
    return LoopSpec(
        load_driver_config(station.driver),
        controller.name,
        setup,
        trajectory,
        limits,
        LOOP_PERIOD_S,
        duration_s=duration,
        mirror=mirror,
    )


def plan_hand(
    db: Session,
    patient: Patient,
    controller: ControllerSettings,
    spec: LoopSpec,
    identify_by_default: bool = True,
) -> tuple[LoopSpec, HandModel | None]:
    """``spec`` with the hand model the controller settings ask for (``docs/control.md``):
    the start-up identification, the patient's last identified hand, or neither; unset,
    the identification if ``identify_by_default`` and the controller has a hand model.
    A protocol session (identification, assessment) gets none: it tracks no trajectory.
    With it, the reused hand (to store with the new run), ``None`` otherwise.

    Raises:
        InvalidFieldError: a hand model for a controller without one; ``previous`` for a patient
            without an identified hand.
    """
    with_model = controller.name in HAND_MODEL_CONTROLLERS
    choice = controller.hand_model or (
        "identify" if with_model and identify_by_default else "nominal"
    )
    if choice == "nominal" or spec.setup is None or spec.trajectory is None:
        return spec, None  # a protocol session (identification, assessment) tracks nothing
    if not with_model:
        raise InvalidFieldError(
            "controller.hand_model",
            f"the {controller.name} controller has no hand model to {choice}; use nominal "
            f"(controllers with one: {', '.join(sorted(HAND_MODEL_CONTROLLERS))})",
        )
    if choice == "previous":
        last = db.scalars(
            select(SessionRun)
            .where(SessionRun.patient_id == patient.id, SessionRun.hand_model.is_not(None))
            .order_by(SessionRun.started_at.desc(), SessionRun.id.desc())
            .limit(1)
        ).first()
        if last is None or last.hand_model is None:
            raise InvalidFieldError(
                "controller.hand_model",
                f"patient {patient.code} has no earlier session with an identified hand; "
                "use identify",
            )
        stored = last.hand_model
        # Reused again, it still names the session that identified it.
        origin = f"session {last.id}" if stored.get("source") == "identified" else stored["source"]
        hand = HandModel.from_json(stored, str(origin))
        return replace(spec, setup=with_hand_model(spec.setup, hand)), hand
    bounds = spec.trajectory.bounds()
    reach = spec.limits.flexion_limit_rad * MIRROR_RANGE_FRACTION
    peak = reach if bounds is None or spec.mirror is not None else np.minimum(bounds[0], reach)
    target = TARGET_FRACTION * np.asarray(peak, dtype=np.float64)
    return replace(spec, identify_target_rad=tuple(float(v) for v in target)), None


class SessionRegistry:
    """The live session of each station; starts them and ends them with the server."""

    def __init__(
        self,
        engine: Engine,
        settings: Settings,
        loop: asyncio.AbstractEventLoop,
        on_frame: Callable[[int, LoopSample], None] | None = None,
    ) -> None:
        self.engine = engine
        self.settings = settings
        self.loop = loop
        self.on_frame = on_frame
        self._by_station: dict[int, SessionRunner] = {}
        self._by_run: dict[int, SessionRunner] = {}
        self._lock = threading.Lock()
        self._starting: set[int] = set()
        self._uses: dict[int, dict[str, int | None]] = {}
        """Per live run, the rows it depends on, by :class:`SessionRun` column (and take)."""
        self.stop_line: StopLine | None = None
        """The emergency stop's own process (``backend.sessions.stop_line``), told of every
        session that starts and ends."""

    def open_stop_line(self, config: LineConfig) -> StopLine:
        """Start the emergency stop's line (its port: ``.port``)."""
        self.stop_line = StopLine(config, self._stopped_on_line)
        return self.stop_line

    def _publish(self) -> None:
        """Tell the stop line the live sessions' loop processes. Under ``self._lock``."""
        if self.stop_line is not None:
            self.stop_line.publish(
                (r.station_id, r.run_id, r.loop_pid)
                for r in self._by_station.values()
                if r.loop_pid is not None
            )

    def _stopped_on_line(self, run_id: int, user_id: int) -> None:
        """Someone pressed stop on the line (the loop has vented): the run faults, in their
        name, with its audit row, as the API's stop by station."""
        runner = self.runner(run_id)
        if runner is None:
            return
        with Session(self.engine, expire_on_commit=False) as db:
            user = db.get(User, user_id)
            if user is not None:
                command_live(db, user, runner, "emergency-stop", by_station=True, via="stop line")

    def runner(self, run_id: int) -> SessionRunner | None:
        with self._lock:
            return self._by_run.get(run_id)

    def on_station(self, station_id: int) -> SessionRunner | None:
        with self._lock:
            return self._by_station.get(station_id)

    def live_run_using(self, db: Session, column: Dependency, row_id: int) -> int | None:
        """The live session (its run id) that depends on the row ``row_id``: one of this
        server's (whatever the database says), or a live run in the database (another
        server's); ``None`` if none does."""
        with self._lock:
            for run_id, uses in self._uses.items():
                if uses[column] == row_id:
                    return run_id
        if column == "take_id":  # kept only in a run's settings: this server's runs above
            return None
        return db.scalar(
            select(SessionRun.id)
            .where(getattr(SessionRun, column) == row_id)
            .where(SessionRun.status.in_(LIVE_STATUSES), SessionRun.ended_at.is_(None))
            .limit(1)
        )

    def refuse_while_live(self, db: Session, column: Dependency, row_id: int, what: str) -> None:
        """Raises ConflictError (409 naming the session) if a live session depends on the row:
        deleting or disabling what a running glove needs would leave it unstoppable."""
        run_id = self.live_run_using(db, column, row_id)
        if run_id is not None:
            raise ConflictError(
                f"{what} is in use by live session {run_id}; stop that session first",
                run_id=run_id,
            )

    def _ended(self, runner: SessionRunner) -> None:
        with self._lock:
            self._by_station.pop(runner.station_id, None)
            self._by_run.pop(runner.run_id, None)
            self._uses.pop(runner.run_id, None)
            self._publish()

    def _claim(self, station_id: int, patient_id: int) -> None:
        with self._lock:
            busy = self._by_station.get(station_id)
            if busy is not None or station_id in self._starting:
                raise ConflictError(
                    f"station {station_id} is running another session",
                    run_id=None if busy is None else busy.run_id,
                )
            for r in self._by_run.values():
                if r.patient_id == patient_id:
                    raise ConflictError(
                        f"patient {patient_id} is in session {r.run_id} already", run_id=r.run_id
                    )
            self._starting.add(station_id)

    def start(self, db: Session, user: User, body: SessionStart) -> int:
        """Start a session; its run id. Blocks until the glove's loop runs (seconds)."""
        booking, patient, station, params = self._resolve(db, body)
        if not station.active:
            raise ConflictError(f"station {station.id} is out of service", station_id=station.id)
        if params.mode == "mirror":
            spec = mirror_spec(db, station, patient, params, body.controller, self)
        elif params.mode == "identification":
            spec = identification_spec(station.driver, patient, params)
        elif params.mode == "assessment":
            spec = assessment_spec(station.driver, patient, params, body.controller)
        elif params.mode == "active":
            refuse_beyond_range(patient, params)
            spec = active_spec(station, params, body.controller, *patient_range(patient))
        else:
            spec = passive_spec(station.driver, patient, params, body.controller)
        spec, reused = plan_hand(db, patient, body.controller, spec, self.settings.identify_hand)
        self._claim(station.id, patient.id)
        try:
            settings: dict[str, Any] = {"parameters": params.model_dump(mode="json")}
            if spec.setup is not None:  # a controller runs (an open-loop protocol has none)
                settings["controller"] = body.controller.model_dump(mode="json")
            if isinstance(params, MirrorParameters) and isinstance(params.source, TakeSource):
                take = db.get(TakeRecord, params.source.take_id)  # checked by mirror_spec
                settings["take_name"] = None if take is None else take.name
            run_id = start_run(
                self.engine,
                params.mode,
                body.controller.name if spec.setup is not None else OPEN_LOOP,
                patient_id=patient.id,
                station_id=station.id,
                booking_id=None if booking is None else booking.id,
                started_by_id=user.id,
                settings=settings,
                server_id=self.settings.server_id,
                hand_model=None if reused is None else reused.to_json(),
            )
            frame = None
            if self.on_frame is not None:
                on_frame, sid = self.on_frame, station.id

                def frame(sample: LoopSample) -> None:
                    on_frame(sid, sample)

            runner = SessionRunner(
                self.engine,
                run_id,
                station.id,
                patient.id,
                spec,
                TelemetryChannel(self.loop),
                self.settings.telemetry_hz,
                self.settings.unattended_pause_s,
                frame,
                self._ended,
                store_assessment if params.mode == "assessment" else None,
            )
            try:
                runner.start()
            except HardwareError as exc:
                # An attempt, not a session: kept for the audit, out of every report.
                finish_run(self.engine, run_id, NOT_STARTED, f"the glove did not start: {exc}")
                raise ConflictError(
                    f"station {station.id}'s glove did not start: {exc}", run_id=run_id
                ) from None
            with self._lock:
                self._by_station[station.id] = runner
                self._by_run[run_id] = runner
                self._uses[run_id] = {
                    "patient_id": patient.id,
                    "station_id": station.id,
                    "booking_id": None if booking is None else booking.id,
                    "started_by_id": user.id,
                    "take_id": getattr(getattr(params, "source", None), "take_id", None),
                }
                self._publish()
            if booking is not None:
                booking.status = "started"
                db.commit()
            return run_id
        finally:
            with self._lock:
                self._starting.discard(station.id)

    def _resolve(
        self, db: Session, body: SessionStart
    ) -> tuple[Booking | None, Patient, Station, Any]:
        booking = None
        if body.booking_id is not None:
            booking = stored(db, Booking, body.booking_id, "booking")
            if booking.status != "booked":
                raise ConflictError(
                    f"booking {booking.id} is {booking.status}", status=booking.status
                )
            patient_id, station_id = booking.patient_id, booking.station_id
            params: Any = body.parameters or _booked_parameters(booking)
        else:
            missing = [
                n for n in ("patient_id", "station_id", "parameters") if getattr(body, n) is None
            ]
            if missing:
                raise InvalidFieldError(missing[0], "required for a session without a booking")
            params = body.parameters
            patient_id, station_id = int(body.patient_id or 0), int(body.station_id or 0)
        patient = stored(db, Patient, patient_id, "patient")
        station = stored(db, Station, station_id, "station")
        return booking, patient, station, params

    def shutdown(self) -> None:
        with self._lock:
            runners = list(self._by_run.values())
        for r in runners:
            r.shutdown()
        if self.stop_line is not None:
            self.stop_line.close()


def _booked_parameters(booking: Booking) -> Any:
    return TypeAdapter(ModeParameters).validate_python(booking.parameters)


def stored_run(db: Session, run_id: int) -> SessionRun:
    """The session ``run_id``, whose patient is still in the database (its ``patient_id``
    is set).

    Raises:
        NotFoundError: no such session, or its patient deleted.
    """
    run = db.get(SessionRun, run_id)
    if run is None or run.patient_id is None:
        raise NotFoundError("session", run_id)
    return run


def reloaded_run(db: Session, run_id: int) -> SessionRun:
    """The session's row as the database has it now: its runner writes it on a
    connection of its own.

    Raises:
        NotFoundError: the row is gone (a command is done on the glove all the same).
    """
    db.expire_all()
    run = db.get(SessionRun, run_id)
    if run is None:
        raise NotFoundError(
            "session",
            run_id,
            f"session {run_id} is not in the database; the request was done on its glove",
        )
    return run


def list_runs(
    db: Session,
    user: User,
    patient_id: int | None,
    station_id: int | None,
    status: str | None,
    limit: int,
) -> list[SessionRun]:
    """The sessions ``user`` may see, newest first, each listing audited."""
    stmt = select(SessionRun).where(SessionRun.patient_id.is_not(None))
    if patient_id is not None:
        stmt = stmt.where(SessionRun.patient_id == patient_id)
    if station_id is not None:
        stmt = stmt.where(SessionRun.station_id == station_id)
    if status is not None:
        stmt = stmt.where(SessionRun.status == status)
    stmt = only_visible(stmt, SessionRun.patient_id, user)
    runs = list(db.scalars(stmt.order_by(SessionRun.started_at.desc()).limit(limit)))
    for r in runs:
        audit(db, user, "read", "session", r.patient_id, f"session {r.id}: listed")
    return runs


def repetitions(db: Session, run_id: int) -> list[ActiveRepetition]:
    """An active session's scored repetitions, per finger, in order."""
    stmt = (
        select(ActiveRepetition)
        .where(ActiveRepetition.run_id == run_id)
        .order_by(ActiveRepetition.repetition, ActiveRepetition.id)
    )
    return list(db.scalars(stmt))


def safety_events(db: Session, run_id: int) -> list[SafetyEventRecord]:
    """The session's safety events, in order."""
    stmt = select(SafetyEventRecord).where(SafetyEventRecord.run_id == run_id)
    return list(db.scalars(stmt.order_by(SafetyEventRecord.id)))


Verb = Literal["pause", "resume", "stop", "emergency-stop", "reset"]


def _act(runner: SessionRunner, user: User, verb: Verb, reason: str) -> None:
    """Do ``verb`` on the live session: the loop process first, the database after."""
    try:
        if verb == "pause":
            runner.pause(user.full_name, reason)
        elif verb == "resume":
            runner.resume(user.full_name)
        elif verb == "stop":
            runner.stop(user.full_name, reason)
        elif verb == "emergency-stop":
            runner.emergency_stop(user.full_name)
        else:
            runner.reset(user.full_name)
    except IllegalTransitionError as exc:
        raise ConflictError(str(exc), status=exc.status) from None


def command_live(
    db: Session,
    user: User,
    runner: SessionRunner,
    verb: Verb,
    reason: str = "",
    by_station: bool = False,
    via: str = "",
) -> None:
    """Authorise and do ``verb`` on a live session, from this server's memory: it works
    whatever the database says (the run's row or its patient gone, the database locked).

    An emergency stop by station is anyone's who is logged in (a person beside the glove
    must be able to vent it, and learns nothing of the patient); the rest is for admins and
    the patient's therapists (a patient missing from the database: admins only). The audit
    row is written with the session's own writes, so a busy database does not delay it; it
    names the path (``via``: "stop line") if not the API.

    Raises:
        NotAllowedError: not the user's patient. ConflictError: the session's state does
            not allow ``verb``.
    """
    anyone = by_station and verb == "emergency-stop"
    if not anyone and not may_see_live(db, user, runner.patient_id):
        refused = f"session {runner.run_id}: {verb} refused: not assigned"
        audit(db, user, "denied", "session", runner.patient_id, refused)
        db.commit()
        raise NotAllowedError(f"patient {runner.patient_id} is not assigned to you")
    what = f"session {runner.run_id} on station {runner.station_id}: {verb}"
    if via:
        what += f" ({via})"
    entry = audit_entry(user, "update", "session", runner.patient_id, what)
    _act(runner, user, verb, reason)
    if not runner.defer(lambda s: s.add(entry)):
        db.add(entry)
        db.commit()


def live_access(db: Session, user: User | None, run_id: int) -> tuple[StreamAccess, str]:
    """May ``user`` (``None``: nobody logged in) watch session ``run_id`` live (audited, as
    :func:`~backend.api.access.stream_access`), and the session's stored status (``""``:
    no such session)."""
    run = db.get(SessionRun, run_id)
    patient = None if run is None or run.patient_id is None else db.get(Patient, run.patient_id)
    patient_id = None if patient is None else patient.id
    access = stream_access(db, user, patient_id, "session", f"session {run_id}: live")
    return access, "" if run is None else run.status


def session_record(db: Session, run_id: int) -> SessionRecordOut:
    """The therapist's notes and the patient's pain of a session (empty if none yet)."""
    record = db.get(SessionRecord, run_id)
    if record is None:
        return SessionRecordOut(run_id=run_id, updated_at=None, updated_by=None)
    who = None if record.updated_by_id is None else db.get(User, record.updated_by_id)
    return SessionRecordOut(
        run_id=run_id,
        notes=record.notes,
        pain_before_nrs=record.pain_before_nrs,
        pain_after_nrs=record.pain_after_nrs,
        updated_at=record.updated_at,
        updated_by=None if who is None else who.full_name,
    )


def write_session_record(
    db: Session, user: User, run_id: int, body: SessionRecordIn
) -> SessionRecordOut:
    """Record ``body`` as the session's notes and pain, by ``user`` now; committed."""
    record = db.get(SessionRecord, run_id)
    if record is None:
        record = SessionRecord(run_id=run_id)
        db.add(record)
    record.notes = body.notes
    record.pain_before_nrs = body.pain_before_nrs
    record.pain_after_nrs = body.pain_after_nrs
    record.updated_at = utcnow()
    record.updated_by_id = user.id
    db.commit()
    return session_record(db, run_id)

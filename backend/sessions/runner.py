"""A running session: the loop process on a station, and what listens to it.

:class:`SessionRunner` owns one :class:`~hardware.process.LoopProcess`. Its pump
thread wakes at the display rate and

* feeds every sample to the :class:`~backend.storage.recorder.SampleRecorder`
  (a chunk committed at least once a second),
* publishes the newest sample to the :class:`~backend.telemetry.channel.TelemetryChannel`
  (and to the 3D hand),
* stores each safety event as it comes, and follows the run's status: a
  latching alarm makes it ``faulted``,
* pauses the session (vented) when no viewer has watched for
  ``unattended_pause_s``, and records why; a pause the loop made itself (a mirror
  source gone quiet) is a ``paused`` status too, with its reason, resumable,
* finishes the run when the trajectory ends, with per-finger statistics.

State changes requested through the API are checked here against the
current status; an illegal one raises :class:`IllegalTransitionError`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

import numpy as np
from sqlalchemy import Engine
from sqlalchemy.exc import IntegrityError, NoResultFound, SQLAlchemyError
from sqlalchemy.orm import Session

from backend.storage.models import ActiveRepetition, SafetyEventRecord, SessionRun, utcnow
from backend.storage.recorder import SampleRecorder, finish_run
from backend.telemetry.channel import TelemetryChannel
from hardware.active import RepetitionResult
from hardware.loop import Instruction, LoopSample
from hardware.process import LoopProcess, LoopSpec
from hardware.safety import Alarm, SafetyEvent
from pamcore.hand_model import PROTOCOL_S, HandModel
from pamcore.parameters import FINGERS, finger_index
from pamcore.trajectories import PassiveTrajectory

log = logging.getLogger(__name__)

LIVE = ("running", "paused", "faulted")
FINISH_ATTEMPTS = 8
"""Tries (with back-off, about 20 s in all) to store a session's end in a busy database."""


class IllegalTransitionError(Exception):
    """The session's status does not allow the request."""

    def __init__(self, message: str, status: str) -> None:
        super().__init__(message)
        self.status = status


def _first_line(exc: Exception) -> str:
    return str(exc).splitlines()[0]


def _finite(values: np.ndarray) -> list[float | None]:
    return [round(float(v), 5) if math.isfinite(v) else None for v in values.ravel()]


def sample_message(s: LoopSample, status: str, identifying: float | None = None) -> dict[str, Any]:
    """The telemetry message of one sample: rad and kPa, NaN as null; while the hand is
    identified at the start, how far that is (0-1, else null); a measurement's instruction
    to the patient (else null); an active session's also its phase, assistance and counts
    (``docs/api.md``)."""
    message: dict[str, Any] = {
        "type": "sample",
        "sequence": s.sequence,
        "t_s": round(s.t_s, 4),
        "clock_s": s.clock_s,
        "desired_rad": _finite(s.desired_rad),
        "measured_rad": _finite(s.measured_rad),
        "error_rad": _finite(s.error_rad),
        "pressure_a_kpa": _finite(s.pressure_kpa[:, 0]),
        "pressure_b_kpa": _finite(s.pressure_kpa[:, 1]),
        "command_a_kpa": _finite(s.command_a_kpa),
        "command_b_kpa": _finite(s.command_b_kpa),
        "safety_state": s.safety_state,
        "status": status,
        "tracking": s.tracking,
        "identifying": identifying,
        "progress": None if s.progress is None else round(s.progress, 4),
        "instruction": None if s.instruction is None else instruction_message(s.instruction),
    }
    if s.active is not None and s.assistance is not None:
        a = s.active
        message["assistance"] = _finite(s.assistance)
        message["active"] = {
            "phase": a.phase,
            "repetitions": a.repetitions,
            "successes": a.successes,
            "level": _finite(a.level),
            "target_rad": _finite(a.target_rad),
            "emg_ratio": None if a.emg_ratio is None else round(a.emg_ratio, 3),
        }
    return message


def instruction_message(i: Instruction) -> dict[str, Any]:
    """A measurement's instruction to the patient: the test, the action (or null), the
    seconds left in this part (or null)."""
    left = None if i.remaining_s is None else round(i.remaining_s, 2)
    return {"test": i.test, "action": i.action, "remaining_s": left}


def repetition_rows(run_id: int, r: RepetitionResult) -> list[ActiveRepetition]:
    """One row per trained finger (target above zero) of a scored repetition."""
    return [
        ActiveRepetition(
            run_id=run_id,
            repetition=r.index,
            finger=FINGERS[i],
            assistance=float(r.level[i]),
            next_assistance=float(r.next_level[i]),
            target_rad=float(r.target_rad[i]),
            reached_rad=float(r.reached_rad[i]) if math.isfinite(r.reached_rad[i]) else None,
            shortfall=float(r.shortfall[i]),
            success=bool(r.success[i]),
            initiated_by=r.initiated_by,
            t_s=r.t_s,
        )
        for i in range(len(FINGERS))
        if r.target_rad[i] > 0.0
    ]


def repetition_message(r: RepetitionResult) -> dict[str, Any]:
    """The telemetry message of a scored repetition."""
    return {
        "type": "repetition",
        "repetition": r.index,
        "assistance": _finite(r.level),
        "next_assistance": _finite(r.next_level),
        "reached_rad": _finite(r.reached_rad),
        "shortfall": _finite(r.shortfall),
        "success": [bool(x) for x in r.success],
        "initiated_by": r.initiated_by,
        "t_s": round(r.t_s, 3),
    }


def completed(spec: LoopSpec) -> str:
    """Why a session that ran to its end ended, in the words of its mode."""
    if spec.protocol is not None:
        return f"the {spec.protocol.name} ran to its end"
    if spec.mirror is not None:
        return f"the planned {spec.duration_s or 0:g} s of mirroring are over"
    if spec.active is not None:
        return f"all {spec.active.repetitions} active repetitions done"
    if isinstance(spec.trajectory, PassiveTrajectory):
        return "all repetitions done"
    return "the take played to its end"  # mirror mode from a recorded take


def _readable(event: SafetyEvent, samples: list[LoopSample]) -> str:
    """The event's message as a therapist reads it.

    The supervisor says only that a finger is "at the edge of its range"; which edge
    and at what angle is in the samples of the same moment: the one nearest the event
    on the supervisor's clock gives the finger's angle (degrees, for people; a flexed
    finger is at the flexion edge, an extended one at the extension edge).
    """
    if event.alarm is not Alarm.ANGLE_SOFT_LIMIT or event.finger is None or not samples:
        return event.message
    nearest = min(samples, key=lambda s: abs(s.clock_s - event.timestamp_s))
    angle_rad = float(nearest.measured_rad[finger_index(event.finger)])
    if not math.isfinite(angle_rad):
        return event.message
    edge = "flexion" if angle_rad >= 0.0 else "extension"
    return (
        f"{event.finger}: at the {edge} edge of its range ({math.degrees(angle_rad):.1f}°), holding"
    )


class SessionRunner:
    """One session on one station, from start to its end."""

    def __init__(
        self,
        engine: Engine,
        run_id: int,
        station_id: int,
        patient_id: int,
        spec: LoopSpec,
        telemetry: TelemetryChannel,
        display_hz: float,
        unattended_pause_s: float,
        on_frame: Callable[[LoopSample], None] | None = None,
        on_end: Callable[[SessionRunner], None] | None = None,
        store_result: Callable[[Session, SessionRunner, Any], None] | None = None,
    ) -> None:
        """``store_result`` writes what a protocol session measured (an assessment's
        results), in one transaction, when it completes and before its end is stored;
        nothing when it does not complete."""
        self.engine = engine
        self.run_id = run_id
        self.station_id = station_id
        self.patient_id = patient_id
        self.spec = spec
        self.telemetry = telemetry
        self.period_s = 1.0 / display_hz
        self.unattended_pause_s = unattended_pause_s
        self._on_frame = on_frame
        self._on_end = on_end
        self._store_result = store_result
        self._proc = LoopProcess(spec)
        self._recorder = SampleRecorder(engine, run_id)
        self._lock = threading.RLock()
        self._halt = threading.Event()
        self._thread: threading.Thread | None = None
        self.status = "running"
        self.identifying = spec.identify_target_rad is not None
        """The hand is being identified before tracking starts (``docs/control.md``)."""
        self.identification_progress = 0.0
        self.fault: str | None = None
        self.pause_reason: str | None = None
        self.progress: float | None = None
        """The newest sample's :attr:`~hardware.loop.LoopSample.progress`, 0-1."""
        self.ended = threading.Event()
        self._finishing = False
        self._closed = False
        self._pending: list[Callable[[Session], None]] = []
        self._last_trouble_log = -math.inf
        self._repetitions_stored = 0

    # -- life ----------------------------------------------------------------------

    def start(self) -> None:
        """Start the loop process (blocks until its loop runs) and the pump thread.

        Raises:
            HardwareError: the glove could not be connected.
        """
        self._proc.start()
        self._publish_status()
        self._thread = threading.Thread(
            target=self._pump, name=f"session-{self.run_id}", daemon=True
        )
        self._thread.start()

    def _pump(self) -> None:
        next_s = time.monotonic()
        while True:
            next_s += self.period_s  # absolute times: the pump's own work does not slow it
            if self._halt.wait(max(0.0, next_s - time.monotonic())):
                return
            try:
                self._pump_once()
            except Exception:  # the session must end cleanly whatever went wrong here
                log.exception("session %d: pump failed; stopping the session", self.run_id)
                self._proc.emergency_stop("server error")
                self._finish("aborted", "server error while recording; the glove vented")
                return
            if self._proc.ended:
                self._pump_once()
                with self._lock:
                    final = "faulted" if self.status == "faulted" else "completed"
                    reason = (
                        f"ended faulted: {self.fault}"
                        if final == "faulted"
                        else completed(self.spec)
                    )
                self._finish(final, reason)
                return

    def _pump_once(self) -> None:
        samples = self._proc.samples()
        events = self._proc.events()
        self._retry_writes()
        try:
            self._recorder.add(samples)
        except SQLAlchemyError as exc:  # busy or unreachable: the recorder keeps its buffer
            self._database_trouble(exc)
        self._on_events(events, samples)
        self._on_repetitions(samples)
        if samples:
            newest = samples[-1]
            self.progress = newest.progress
            if self.identifying:
                # Loop time since the start: the protocol's (a pause starts it over, so
                # this is a lower bound of what is left, never more than 99 % until done).
                self.identification_progress = round(min(newest.t_s / PROTOCOL_S, 0.99), 3)
            self.telemetry.publish(
                sample_message(
                    newest, self.status, self.identification_progress if self.identifying else None
                )
            )
            if self._on_frame is not None:
                self._on_frame(newest)
        with self._lock:
            unwatched = self.telemetry.unwatched_for_s()
            if self.status == "running" and unwatched > self.unattended_pause_s:
                self._pause_locked(
                    f"no one has watched the session for {unwatched:.0f} s", "unattended"
                )

    def _on_events(self, events: list[SafetyEvent | HandModel], samples: list[LoopSample]) -> None:
        for event in events:
            if isinstance(event, HandModel):
                self._on_hand_identified(event)
            else:
                self._on_event(event, samples)

    def _on_hand_identified(self, hand: HandModel) -> None:
        stored = hand.to_json()

        def write(db: Session) -> None:
            run = db.get(SessionRun, self.run_id)
            if run is not None:
                run.hand_model = stored

        self._write(write)
        self.identifying = False
        self._store_event("hand_identified", "low", hand.summary())

    def _on_repetitions(self, samples: list[LoopSample]) -> None:
        """Store each newly scored repetition of an active session, once.

        Each sample carries the last one scored, so a dropped sample loses nothing: the
        next carries it too (repetitions are seconds apart, samples 10 ms).
        """
        for s in samples:
            last = None if s.active is None else s.active.last
            if last is None or last.index <= self._repetitions_stored:
                continue
            self._repetitions_stored = last.index
            rows = repetition_rows(self.run_id, last)
            self._write(lambda db, rows=rows: db.add_all(rows))  # type: ignore[misc]
            self.telemetry.publish(repetition_message(last))

    def _on_event(self, event: SafetyEvent, samples: list[LoopSample]) -> None:
        self._store_event(
            event.alarm.value,
            event.priority.value,
            _readable(event, samples),
            event.finger,
            event.latched,
        )
        with self._lock:
            if event.latched and self.status in ("running", "paused"):
                self._fault_locked(f"{event.alarm.value}: {event.message}")
            elif event.alarm is Alarm.SOURCE_PAUSE and self.status == "running":
                # The loop paused itself (the healthy hand's source is gone): say so.
                self._proc.pause()
                self.pause_reason = event.message
                self._set_status("paused")

    def _fault_locked(self, reason: str) -> None:
        # The loop holds the trajectory while faulted (as paused): after the reset the
        # session goes on from where the fault stopped it, its time not counted.
        self._proc.pause()
        self.fault = reason
        self._set_status("faulted")

    def _store_event(
        self,
        alarm: str,
        priority: str,
        message: str,
        finger: str | None = None,
        latched: bool = False,
    ) -> None:
        at = utcnow()
        rec = SafetyEventRecord(
            run_id=self.run_id,
            at=at,
            alarm=alarm,
            priority=priority,
            message=message,
            finger=finger,
            latched=latched,
        )
        self._write(lambda db: db.add(rec))
        self.telemetry.publish(
            {
                "type": "event",
                "at": at.isoformat(),
                "alarm": alarm,
                "priority": priority,
                "message": message,
                "finger": finger,
                "latched": latched,
            }
        )

    def _set_status(self, status: str, reason: str = "") -> None:
        self.status = status

        def write(db: Session) -> None:
            run = db.get(SessionRun, self.run_id)
            if run is None:  # deleted behind the server's back; the glove obeys all the same
                return
            run.status = status
            if reason:
                run.end_reason = reason

        self._write(write)
        self._publish_status()

    # -- database writes that must not be lost to a busy database -------------------

    def _write(self, change: Callable[[Session], None]) -> None:
        """Apply ``change`` in a transaction now, or later if the database is busy.

        From any thread but the pump's (an API request: pause, emergency stop), the change
        is only queued and the pump writes it within a display period: a busy or locked
        database must never hold up the answer to a stop (the glove has vented already).
        """
        with self._lock:
            self._pending.append(change)
        if threading.current_thread() is self._thread or self._thread is None:
            self._retry_writes()

    def defer(self, change: Callable[[Session], None]) -> bool:
        """Write ``change`` (an audit row of a stop, say) with the session's next writes,
        without waiting for the database; ``False`` if the session has stored its end
        already (the caller writes it itself)."""
        with self._lock:
            if self._closed:
                return False
            self._pending.append(change)
            return True

    def _retry_writes(self) -> bool:
        with self._lock:
            pending, self._pending = self._pending, []
        if not pending:
            return True
        try:
            with Session(self.engine) as db, db.begin():
                for change in pending:
                    change(db)
        except IntegrityError:
            # A row the session writes about is gone (its run deleted behind the server's
            # back): no retry brings it back. Each change alone, so one that can never be
            # written does not hold up the others (an audit row of the stop, say).
            for change in pending:
                try:
                    with Session(self.engine) as db, db.begin():
                        change(db)
                except IntegrityError as exc:
                    log.error("session %d: a write dropped: %s", self.run_id, _first_line(exc))
        except SQLAlchemyError as exc:
            with self._lock:
                self._pending = pending + self._pending
            self._database_trouble(exc)
            return False
        return True

    def _database_trouble(self, exc: SQLAlchemyError) -> None:
        now = time.monotonic()
        if now - self._last_trouble_log > 5.0:  # once per episode, not 50 times a second
            log.warning(
                "session %d: database busy, writes kept for later: %s",
                self.run_id,
                _first_line(exc),
            )
            self._last_trouble_log = now

    def _publish_status(self) -> None:
        self.telemetry.publish(
            {
                "type": "status",
                "status": self.status,
                "fault": self.fault,
                "reason": self.pause_reason if self.status == "paused" else None,
                "run_id": self.run_id,
                "at": datetime.now(UTC).isoformat(),
            }
        )

    def _finish(self, status: str, reason: str) -> None:
        with self._lock:
            if self._finishing:
                return
            self._finishing = True
        self._halt.set()
        if self._thread is not None and threading.current_thread() is not self._thread:
            self._thread.join()  # the recorder is the pump's alone until it has stopped
        self._proc.stop()
        self._pump_remaining()
        result = self._proc.result
        if status == "completed" and result is not None and self._store_result is not None:
            store = self._store_result
            self._write(lambda db: store(db, self, result))
        for attempt in range(FINISH_ATTEMPTS):
            try:
                self._recorder.flush()
                if self._retry_writes():
                    finish_run(self.engine, self.run_id, status, reason)
                    break
            except (IntegrityError, NoResultFound) as exc:  # the run's row is gone for good
                log.error("session %d: its end cannot be stored: %s", self.run_id, _first_line(exc))
                break
            except SQLAlchemyError as exc:
                self._database_trouble(exc)
            time.sleep(min(0.5 * 2**attempt, 5.0))
        else:
            # The glove is vented and the loop gone; the next start marks the run aborted.
            log.error(
                "session %d: could not store its end; it will be marked aborted on the next start",
                self.run_id,
            )
        with self._lock:
            self._closed = True
        self._retry_writes()  # whatever was deferred while the end was being stored
        self.status = status
        self._publish_status()
        self.telemetry.close()
        self.ended.set()
        if self._on_end is not None:
            self._on_end(self)

    def _pump_remaining(self) -> None:
        samples = self._proc.samples()
        self._recorder.extend(samples)
        self._on_events(self._proc.events(), samples)
        self._on_repetitions(samples)

    # -- requests (API threads) ------------------------------------------------------------

    def _require(self, allowed: tuple[str, ...], what: str) -> None:
        if self.status not in allowed:
            raise IllegalTransitionError(
                f"cannot {what} a session that is {self.status}", self.status
            )

    def _pause_locked(self, reason: str, alarm: str = "paused") -> None:
        self._proc.pause()
        self.pause_reason = reason
        # The event first: whoever sees the session paused finds why in its events.
        self._store_event(alarm, "medium", f"session paused, glove vented: {reason}")
        self._set_status("paused")

    def pause(self, by: str, reason: str = "") -> None:
        with self._lock:
            self._require(("running",), "pause")
            self._pause_locked(f"by {by}" + (f": {reason}" if reason else ""))

    def resume(self, by: str) -> None:
        with self._lock:
            if self.status == "faulted":
                raise IllegalTransitionError(
                    "a faulted session needs a reset before it can resume", self.status
                )
            self._require(("paused",), "resume")
            self._proc.resume()
            self.pause_reason = None
            self._store_event("resumed", "low", f"session resumed by {by}")
            self._set_status("running")

    @property
    def loop_pid(self) -> int | None:
        """The process id of the session's loop process (the stop line signals it)."""
        return self._proc.pid

    def emergency_stop(self, by: str) -> None:
        """Vent now; allowed in any live state (pressing it twice is harmless)."""
        self._proc.emergency_stop(f"{by} (dashboard)")
        with self._lock:
            if self.status in ("running", "paused"):
                self._fault_locked(f"emergency_stop: emergency stop from {by}")

    def reset(self, by: str) -> None:
        """Clear a fault; the session stays paused until someone resumes it."""
        with self._lock:
            self._require(("faulted",), "reset")
            self._proc.pause()
            self._proc.reset(by)
            self.fault = None
            self.pause_reason = f"reset by {by} after a fault"
            self._set_status("paused")

    def stop(self, by: str, reason: str = "") -> None:
        with self._lock:
            self._require(LIVE, "stop")
            faulted = self.status == "faulted"
        why = f"stopped by {by}" + (f": {reason}" if reason else "")
        self._finish("faulted" if faulted else "aborted", why)

    def shutdown(self) -> None:
        """The server is stopping: end the session as aborted."""
        if not self.ended.is_set():
            self._finish("aborted", "the server shut down during the session")

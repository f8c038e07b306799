"""The safety supervisor: between controller and driver, the only path to the valves.

Every period the control loop hands it the sensor frame (:meth:`SafetySupervisor.check_frame`)
and the controller's pressures (:meth:`SafetySupervisor.command`). It caps the
pressures, limits how fast they rise, holds flexion or extension at the
patient's range, and sends the result, as a
:class:`~hardware.driver.SupervisedCommand`, to the driver. Any fault in the
alarm table (``docs/safety.md``) vents every chamber and **latches**: the
supervisor vents on every later period until a person calls :meth:`reset`.
Nothing restarts by itself. :meth:`emergency_stop` vents at once from any
thread; a watchdog thread vents if the control loop stops ticking.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from hardware.broadcast import Broadcast
from hardware.clock import Clock, MonotonicClock
from hardware.driver import GloveDriver, SensorFrame, SupervisedCommand
from hardware.errors import HardwareError
from hardware.oscillation import BLOCK_S, WINDOW_BLOCKS, OscillationDetector
from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import (
    CHAMBER_A_MAX_KPA,
    CHAMBER_B_MAX_KPA,
    FINGERS,
    N_FINGERS,
    table2_arrays,
)

log = logging.getLogger(__name__)

RANGE_BACKOFF_KPA_PER_RAD = 400.0
"""How much a chamber's pressure is cut per radian beyond the patient's range."""
HOLD_RELEASE_BAND_RAD = 0.02
"""A hold at an edge ends only with the finger this far back inside (four times the flex
sensor's noise), so that noise about the edge does not release and re-engage it."""


class Priority(StrEnum):
    """Alarm priority, after IEC 60601-1-8."""

    HIGH = "high"
    MEDIUM = "medium"
    LOW = "low"


class Alarm(StrEnum):
    """Every condition the supervisor reports (the alarm table of ``docs/safety.md``)."""

    EMERGENCY_STOP = "emergency_stop"
    SENSOR_NOT_FINITE = "sensor_not_finite"
    SENSOR_OUT_OF_RANGE = "sensor_out_of_range"
    SENSOR_STUCK = "sensor_stuck"
    SENSOR_JUMP = "sensor_jump"
    FRAME_STALE = "frame_stale"
    DEVICE_UNHEALTHY = "device_unhealthy"
    LINK_LOST = "link_lost"
    ANGLE_HARD_LIMIT = "angle_hard_limit"
    OSCILLATION = "oscillation"
    OVERSHOOT = "overshoot"
    PRESSURE_MISMATCH = "pressure_mismatch"
    COMMAND_NOT_FINITE = "command_not_finite"
    DEADLINE_MISSED = "deadline_missed"
    LOOP_STALLED = "loop_stalled"
    ANGLE_SOFT_LIMIT = "angle_soft_limit"
    OVERSHOOT_HOLD = "overshoot_hold"
    PRESSURE_CAPPED = "pressure_capped"
    RESET = "reset"
    SOURCE_HOLD = "source_hold"
    SOURCE_RAMP = "source_ramp"
    SOURCE_PAUSE = "source_pause"
    SOURCE_BACK = "source_back"


@dataclass(frozen=True)
class AlarmSpec:
    priority: Priority
    latches: bool
    response: str


ALARMS: dict[Alarm, AlarmSpec] = {
    Alarm.EMERGENCY_STOP: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.SENSOR_NOT_FINITE: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.SENSOR_OUT_OF_RANGE: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.SENSOR_STUCK: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.SENSOR_JUMP: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.FRAME_STALE: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.DEVICE_UNHEALTHY: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.LINK_LOST: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.ANGLE_HARD_LIMIT: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.OSCILLATION: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.OVERSHOOT: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.PRESSURE_MISMATCH: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.COMMAND_NOT_FINITE: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.DEADLINE_MISSED: AlarmSpec(Priority.HIGH, True, "vent all, latch"),
    Alarm.LOOP_STALLED: AlarmSpec(Priority.HIGH, True, "vent all from the watchdog, latch"),
    Alarm.ANGLE_SOFT_LIMIT: AlarmSpec(Priority.MEDIUM, False, "hold pressure in that direction"),
    Alarm.OVERSHOOT_HOLD: AlarmSpec(Priority.MEDIUM, False, "hold pressure in that direction"),
    Alarm.PRESSURE_CAPPED: AlarmSpec(Priority.LOW, False, "clip to the cap"),
    Alarm.RESET: AlarmSpec(Priority.LOW, False, "resume from vented"),
    # Mirror mode: the healthy hand's source went quiet, step by step (docs/mirror.md).
    Alarm.SOURCE_HOLD: AlarmSpec(Priority.MEDIUM, False, "hold the last setpoint"),
    Alarm.SOURCE_RAMP: AlarmSpec(Priority.MEDIUM, False, "ramp the setpoint back to rest"),
    Alarm.SOURCE_PAUSE: AlarmSpec(Priority.MEDIUM, False, "pause the session (vented)"),
    Alarm.SOURCE_BACK: AlarmSpec(Priority.LOW, False, "follow the source again"),
}


@dataclass(frozen=True)
class SafetyEvent:
    """One alarm or state change, timestamped on the supervisor's clock."""

    timestamp_s: float
    alarm: Alarm
    priority: Priority
    message: str
    finger: str | None = None
    latched: bool = False


def _table2(i: int) -> FloatArray:
    return table2_arrays()[i]


@dataclass(frozen=True)
class SafetyLimits:
    """Limits the supervisor enforces. Defaults: the paper's caps and Table 2's range.

    Attributes:
        max_a_kpa, max_b_kpa: chamber caps, at most 180 and 60 kPa; lower per patient.
        max_rise_kpa_s: fastest allowed rise of a commanded pressure.
        flexion_limit_rad, extension_limit_rad: the patient's measured range ``(5,)``.
        angle_margin_rad: beyond the range by this much is a fault (hard limit).
        angle_bounds_rad: a reading outside is implausible for a flex sensor on a finger.
        pressure_bounds_kpa: a pressure reading outside is implausible.
        max_angle_rate_rad_s, jump_tolerance_rad: a change between frames larger
            than rate·dt plus the tolerance (sensor noise) is an impossible jump.
        stuck_s, stuck_command_kpa: a reading frozen this long while the finger's
            command moved this much is a stuck sensor.
        stale_s: no new frame for this long is a stale link.
        mismatch_kpa, mismatch_s: measured chamber pressure this far from the command
            for this long is a stuck or leaking valve.
        missed_deadlines: this many consecutive missed deadlines trip the watchdog.
        stall_periods: the watchdog vents if the loop has not ticked for this many periods.
        oscillation_error_rad, oscillation_pressure_kpa: RMS above 1 Hz of a finger's
            tracking error, or of a chamber's pressure, that trips ``oscillation`` when
            sustained (:mod:`hardware.oscillation`; the reasoning is in docs/safety.md).
        overshoot_margin_rad: a finger this far past its prescribed peak, or below its
            prescribed rest, is held (``overshoot_hold``) ...
        overshoot_hold_s: ... and if it stays there this long, vented (``overshoot``).
    """

    max_a_kpa: float = CHAMBER_A_MAX_KPA
    max_b_kpa: float = CHAMBER_B_MAX_KPA
    max_rise_kpa_s: float = 600.0
    flexion_limit_rad: FloatArray = field(default_factory=lambda: _table2(0))
    extension_limit_rad: FloatArray = field(default_factory=lambda: _table2(1))
    angle_margin_rad: float = 0.15
    angle_bounds_rad: tuple[float, float] = (-1.2, 2.8)
    pressure_bounds_kpa: tuple[float, float] = (-10.0, 250.0)
    max_angle_rate_rad_s: float = 30.0
    jump_tolerance_rad: float = 0.05
    stuck_s: float = 0.5
    stuck_command_kpa: float = 20.0
    stale_s: float = 0.05
    mismatch_kpa: float = 30.0
    mismatch_s: float = 1.0
    missed_deadlines: int = 3
    stall_periods: int = 5
    oscillation_error_rad: float = 0.03
    oscillation_pressure_kpa: float = 5.0
    overshoot_margin_rad: float = 0.05
    overshoot_hold_s: float = 0.5

    def __post_init__(self) -> None:
        require_finite_in_range("max_a_kpa", self.max_a_kpa, 0.0, CHAMBER_A_MAX_KPA,
                                low_inclusive=False)  # fmt: skip
        require_finite_in_range("max_b_kpa", self.max_b_kpa, 0.0, CHAMBER_B_MAX_KPA,
                                low_inclusive=False)  # fmt: skip
        require_finite_in_range("max_rise_kpa_s", self.max_rise_kpa_s, 0.0, 1e5,
                                low_inclusive=False)  # fmt: skip
        for name in ("flexion_limit_rad", "extension_limit_rad"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (N_FINGERS,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ParameterError(name, f"must be {N_FINGERS} finite angles >= 0 rad")
            object.__setattr__(self, name, arr)
        require_finite_in_range("angle_margin_rad", self.angle_margin_rad, 0.0, 0.5)
        require_finite_in_range("overshoot_margin_rad", self.overshoot_margin_rad, 0.0, 0.5)
        positive = ("max_angle_rate_rad_s", "jump_tolerance_rad", "stuck_s", "stuck_command_kpa",
                    "stale_s", "mismatch_kpa", "mismatch_s", "oscillation_error_rad",
                    "oscillation_pressure_kpa", "overshoot_hold_s")  # fmt: skip
        for name in positive:
            require_finite_in_range(name, getattr(self, name), 0.0, 1e6, low_inclusive=False)
        if self.missed_deadlines < 1 or self.stall_periods < 2:
            raise ParameterError("missed_deadlines", "must be >= 1 (and stall_periods >= 2)")


class SafetySupervisor:
    """Checks, limits and forwards every pressure command; vents and latches on faults."""

    def __init__(
        self,
        driver: GloveDriver,
        limits: SafetyLimits | None = None,
        clock: Clock | None = None,
        period_s: float = 0.01,
    ) -> None:
        self.driver = driver
        self.limits = limits or SafetyLimits()
        self.clock = clock or MonotonicClock()
        self.period_s = period_s
        self.events: Broadcast[SafetyEvent] = Broadcast()
        self.history: list[SafetyEvent] = []
        self._lock = threading.RLock()
        self._latched: SafetyEvent | None = None
        self.reset_count = 0
        lim = self.limits
        self._oscillation = OscillationDetector(
            np.concatenate([np.full(N_FINGERS, lim.oscillation_error_rad),
                            np.full(2 * N_FINGERS, lim.oscillation_pressure_kpa)]),
            period_s,
        )  # fmt: skip
        self._watched = np.full(3 * N_FINGERS, np.nan)
        self._prescription: tuple[FloatArray, FloatArray] | None = None
        self._rearm()
        self._watchdog: threading.Thread | None = None
        self._watchdog_stop = threading.Event()
        self._last_tick_s = self.clock.now()

    def _rearm(self) -> None:
        self._last_a = np.zeros(N_FINGERS)
        self._last_b = np.zeros(N_FINGERS)
        self._last_command_s: float | None = None
        self._prev: SensorFrame | None = None
        self._last_new_frame_s: float | None = None
        self._frozen_since = np.full(N_FINGERS, math.nan)
        self._frozen_command = np.zeros((N_FINGERS, 2))
        self._mismatch_since = np.full((N_FINGERS, 2), math.nan)
        self._missed_in_row = 0
        self._soft_limit_active = np.zeros((N_FINGERS, 2), dtype=bool)
        self._range_level = np.full((N_FINGERS, 2), math.nan)
        self._overshoot_holding = np.zeros((N_FINGERS, 2), dtype=bool)
        self._prescription_level = np.full((N_FINGERS, 2), math.nan)
        self._overshoot_since = np.full((N_FINGERS, 2), math.nan)
        self._setpoint: FloatArray | None = None
        self._oscillation.reset()
        self._capping = False
        self._raised_since_latch: set[tuple[Alarm, int | None]] = set()

    # -- state -----------------------------------------------------------------

    @property
    def faulted(self) -> bool:
        """True from a latching alarm until :meth:`reset`."""
        return self._latched is not None

    @property
    def fault(self) -> SafetyEvent | None:
        """The alarm that latched, if any."""
        return self._latched

    @property
    def state(self) -> str:
        return "faulted" if self.faulted else "ok"

    def _emit(self, alarm: Alarm, message: str, finger: int | None = None) -> SafetyEvent:
        spec = ALARMS[alarm]
        event = SafetyEvent(
            timestamp_s=self.clock.now(),
            alarm=alarm,
            priority=spec.priority,
            message=message,
            finger=None if finger is None else FINGERS[finger],
            latched=spec.latches,
        )
        self.history.append(event)
        self.events.publish(event)
        level = logging.ERROR if spec.priority is Priority.HIGH else logging.INFO
        log.log(level, "safety %s: %s", alarm.value, message)
        return event

    def notify(self, alarm: Alarm, message: str, finger: int | None = None) -> SafetyEvent:
        """Report a condition that does not latch (a source dropping out in mirror mode).

        Raises:
            ValueError: for an alarm that latches; those go through :meth:`trip`.
        """
        if ALARMS[alarm].latches:
            raise ValueError(f"{alarm.value} latches: trip() it")
        with self._lock:
            return self._emit(alarm, message, finger)

    def vent(self) -> None:
        """Vent on purpose (not a fault): the end of a session or a measurement step."""
        with self._lock:
            self.driver.vent()
            self._last_a = np.zeros(N_FINGERS)
            self._last_b = np.zeros(N_FINGERS)

    def trip(self, alarm: Alarm, message: str, finger: int | None = None) -> None:
        """Raise a latching alarm: vent now, and on every period until reset."""
        with self._lock:
            self.vent()
            key = (alarm, finger)
            if key in self._raised_since_latch:
                return  # latched already: one event per condition, not one per period
            self._raised_since_latch.add(key)
            event = self._emit(alarm, message, finger)
            if self._latched is None:
                self._latched = event

    def emergency_stop(self, source: str) -> None:
        """Vent every chamber now and latch. Safe from any thread, any number of times."""
        self.trip(Alarm.EMERGENCY_STOP, f"emergency stop from {source}")

    def reset(self, by: str) -> None:
        """A person clears the latch; pressures then rise again from zero.

        Raises:
            ValueError: without the name of the person resetting.
        """
        if not by.strip():
            raise ValueError("a reset needs the name of the person who resets")
        with self._lock:
            if self._latched is None:
                return
            cleared = self._latched
            self._latched = None
            self._rearm()
            self.reset_count += 1
            self._emit(Alarm.RESET, f"reset by {by} after {cleared.alarm.value}")

    def prescribe(self, peak_rad: FloatArray | None, rest_rad: FloatArray | None = None) -> None:
        """The prescription the ``overshoot`` alarm holds a finger to: its trajectory's
        highest and lowest angle ``(5,)``, rad; ``None`` for none (a live source)."""
        with self._lock:
            if peak_rad is None or rest_rad is None:
                self._prescription = None
                return
            peak = np.asarray(peak_rad, dtype=np.float64).copy()
            rest = np.asarray(rest_rad, dtype=np.float64).copy()
            if (
                peak.shape != (N_FINGERS,)
                or rest.shape != (N_FINGERS,)
                or not (
                    np.all(np.isfinite(peak)) and np.all(np.isfinite(rest)) and np.all(rest <= peak)
                )
            ):
                raise ParameterError("prescription", f"needs {N_FINGERS} finite rest <= peak, rad")
            self._prescription = (peak, rest)

    # -- per-period checks -----------------------------------------------------

    def link_lost(self, reason: str) -> None:
        """The driver could not read a frame."""
        self.trip(Alarm.LINK_LOST, f"lost contact with the glove: {reason}")

    def deadline(self, missed: bool) -> None:
        """Report each period whether its deadline was missed (the watchdog's input)."""
        with self._lock:
            self._last_tick_s = self.clock.now()
            self._missed_in_row = self._missed_in_row + 1 if missed else 0
            if self._missed_in_row >= self.limits.missed_deadlines and not self.faulted:
                self.trip(Alarm.DEADLINE_MISSED,
                          f"{self._missed_in_row} control deadlines missed in a row")  # fmt: skip

    def check_frame(self, frame: SensorFrame, desired_rad: FloatArray | None = None) -> bool:
        """Plausibility of one frame, and of the tracking that led to it (``oscillation``,
        given ``desired_rad`` ``(5,)``, the period's setpoint); a failure trips. Returns
        whether all is well.

        Vectorised over fingers: it runs every period, up to 1 kHz.
        """
        lim = self.limits
        now = self.clock.now()
        angles = np.asarray(frame.angles_rad, dtype=np.float64)
        pressures = np.asarray(frame.pressures_kpa, dtype=np.float64)
        with self._lock:
            prev = self._prev
            new = prev is None or frame.sequence > prev.sequence
            if new:
                self._last_new_frame_s = now
            elif self._last_new_frame_s is not None and now - self._last_new_frame_s > lim.stale_s:
                self.trip(
                    Alarm.FRAME_STALE, f"no new frame for {now - self._last_new_frame_s:.3f} s"
                )
            if not frame.healthy:
                self.trip(Alarm.DEVICE_UNHEALTHY, "the glove reports a fault")
            self._check_fingers(angles, pressures, prev if new else None, frame, now)
            self._setpoint = None if desired_rad is None else np.asarray(desired_rad, np.float64)
            if new and not self.faulted:
                self._check_oscillation(angles, pressures, desired_rad)
            if new:
                self._prev = frame
            return not self.faulted

    def _check_oscillation(self, angles: FloatArray, pressures: FloatArray,
                           desired_rad: FloatArray | None) -> None:  # fmt: skip
        """Feed the detector one sample: each finger's error (when the setpoint is known)
        and each driven chamber's pressure; trip on the first channel that oscillates.

        A vented chamber (last command zero) is not watched: its pressure decays by itself,
        and a vent from 180 kPa would read as a large swing; it is watched again, from
        rest, once it is driven."""
        w = self._watched
        if desired_rad is None:
            w[:N_FINGERS] = np.nan
        else:
            np.subtract(desired_rad, angles, out=w[:N_FINGERS])
        w[N_FINGERS : 2 * N_FINGERS] = np.where(self._last_a > 0.0, pressures[:, 0], np.nan)
        w[2 * N_FINGERS :] = np.where(self._last_b > 0.0, pressures[:, 1], np.nan)
        if not self._oscillation.update(w):
            return
        det = self._oscillation
        c = int(np.flatnonzero(det.tripped)[0])
        finger, kind = c % N_FINGERS, c // N_FINGERS
        what = ("tracking error", "chamber A pressure", "chamber B pressure")[kind]
        unit, limit = ("rad", self.limits.oscillation_error_rad) if kind == 0 else (
            "kPa", self.limits.oscillation_pressure_kpa)  # fmt: skip
        self.trip(
            Alarm.OSCILLATION,
            f"{FINGERS[finger]}: {what} oscillating at {det.frequency_hz(c):.1f} Hz, "
            f"±{det.amplitude(c):.3g} {unit} (more than {limit:g} {unit} RMS above 1 Hz "
            f"for {WINDOW_BLOCKS * BLOCK_S:g} s)",
            finger,
        )

    def _first(self, alarm: Alarm, mask: np.ndarray, describe: Callable[[int], str]) -> bool:
        """Trip ``alarm`` on the first finger in ``mask``; whether any was."""
        if not mask.any():  # the common case, without building the index array
            return False
        i = int(np.flatnonzero(mask)[0])
        self.trip(alarm, f"{FINGERS[i]}: {describe(i)}", i)
        return True

    def _check_fingers(
        self,
        angles: FloatArray,
        pressures: FloatArray,
        prev: SensorFrame | None,
        frame: SensorFrame,
        now: float,
    ) -> None:
        lim = self.limits
        finite = np.isfinite(angles) & np.all(np.isfinite(pressures), axis=1)
        if self._first(Alarm.SENSOR_NOT_FINITE, ~finite, lambda i: "sensor reads NaN or infinity"):
            return
        lo, hi = lim.angle_bounds_rad
        plo, phi = lim.pressure_bounds_kpa
        implausible = (
            (angles < lo) | (angles > hi) | np.any((pressures < plo) | (pressures > phi), axis=1)
        )
        if self._first(
            Alarm.SENSOR_OUT_OF_RANGE,
            implausible,
            lambda i: f"reading {angles[i]:.3f} rad, {pressures[i]} kPa is implausible",
        ):
            return
        beyond = (angles > lim.flexion_limit_rad + lim.angle_margin_rad) | (
            -angles > lim.extension_limit_rad + lim.angle_margin_rad
        )
        if self._first(
            Alarm.ANGLE_HARD_LIMIT,
            beyond,
            lambda i: f"{angles[i]:.3f} rad is beyond the range plus margin",
        ):
            return
        if prev is None:
            return
        dt = frame.timestamp_s - prev.timestamp_s
        step = angles - np.asarray(prev.angles_rad)
        jump = np.abs(step) > lim.max_angle_rate_rad_s * max(dt, 0.0) + lim.jump_tolerance_rad
        if self._first(
            Alarm.SENSOR_JUMP,
            jump,
            lambda i: f"angle jumped {step[i]:+.3f} rad in {dt * 1e3:.1f} ms",
        ):
            return
        # Stuck: bit-identical readings while the command for this finger moved.
        command = np.column_stack([self._last_a, self._last_b])
        moving = (step != 0.0) | np.isnan(self._frozen_since)
        self._frozen_since[moving] = now
        self._frozen_command[moving] = command[moving]
        stuck = (now - self._frozen_since >= lim.stuck_s) & (
            np.max(np.abs(command - self._frozen_command), axis=1) >= lim.stuck_command_kpa
        )
        if self._first(
            Alarm.SENSOR_STUCK,
            stuck,
            lambda i: (
                f"reading frozen at {angles[i]:.3f} "
                f"rad for {now - self._frozen_since[i]:.2f} s while the command moved"
            ),
        ):
            return
        # Valves: each chamber's measured pressure must follow its command.
        off = np.abs(pressures - command) > lim.mismatch_kpa
        self._mismatch_since[~off] = np.nan
        self._mismatch_since[off & np.isnan(self._mismatch_since)] = now
        late = np.any(now - self._mismatch_since >= lim.mismatch_s, axis=1)
        self._first(
            Alarm.PRESSURE_MISMATCH,
            late,
            lambda i: (
                f"chambers read {pressures[i]} kPa "
                f"against {command[i]} commanded for {lim.mismatch_s:g} s"
            ),
        )

    def command(self, pressure_a_kpa: FloatArray, pressure_b_kpa: FloatArray,
                angles_rad: FloatArray, measured_kpa: FloatArray | None = None,
                ) -> SupervisedCommand | None:  # fmt: skip
        """Limit the controller's pressures and send them; vent instead while faulted.

        ``measured_kpa`` ``(5, 2)``, the chamber pressures of the frame, lets the
        range limit stop a rise at once rather than after the chamber catches up.
        Returns what was sent, or ``None`` when it vented.
        """
        lim = self.limits
        with self._lock:
            now = self.clock.now()
            if self.faulted:
                self.driver.vent()
                return None
            a = np.asarray(pressure_a_kpa, dtype=np.float64).copy()
            b = np.asarray(pressure_b_kpa, dtype=np.float64).copy()
            if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
                self.trip(Alarm.COMMAND_NOT_FINITE, "the controller asked for NaN or infinity")
                return None
            capped = np.any(a > lim.max_a_kpa) or np.any(b > lim.max_b_kpa)
            a = np.clip(a, 0.0, lim.max_a_kpa)
            b = np.clip(b, 0.0, lim.max_b_kpa)
            if capped and not self._capping:
                self._emit(Alarm.PRESSURE_CAPPED, "a command above the cap was clipped")
            self._capping = bool(capped)
            since = self.period_s if self._last_command_s is None else now - self._last_command_s
            rise = lim.max_rise_kpa_s * max(since, self.period_s)
            a = np.minimum(a, self._last_a + rise)
            b = np.minimum(b, self._last_b + rise)
            angles = np.asarray(angles_rad, dtype=np.float64)
            self._hold_at_range(a, b, angles, measured_kpa)
            if self._hold_to_prescription(a, b, angles, measured_kpa, now):
                return None
            command = SupervisedCommand.issue(a, b)
            try:
                self.driver.send(command)
            except HardwareError as exc:
                # A failed write is a lost link, not a crash of the control loop.
                self.link_lost(str(exc))
                return None
            self._last_a, self._last_b = a, b
            self._last_command_s = now
            return command

    def _hold(self, a: FloatArray, b: FloatArray, over: tuple[FloatArray, FloatArray],
              setpoint_over: tuple[FloatArray, FloatArray] | None,
              measured_kpa: FloatArray | None, level: FloatArray
              ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Hold pressure in the direction of an edge the finger reached.

        ``over`` is how far past the flexion and the extension edge each finger is, rad
        (>= 0: at or past it), ``setpoint_over`` the same of the period's setpoint. At the
        edge the chamber's pressure is held at a *level* (``level`` ``(5, 2)``, NaN where not
        holding): what was last commanded, or less if the chamber holds less now. Past the
        edge the command is the level less ``RANGE_BACKOFF_KPA_PER_RAD`` per rad beyond it, so
        the finger comes back. The hold is released once the finger is back inside by
        ``HOLD_RELEASE_BAND_RAD`` (clear of sensor noise: no chatter at the edge) and either
        the controller asks for no more than the level or the setpoint is inside the edge:
        a controller still pushing towards a setpoint past the edge is held where the
        finger came to rest, instead of being let through and held again at each crossing
        (a limit cycle of about 2.3 Hz with every controller, docs/safety.md). Returns
        whether each chamber is held, (A, B)."""
        masks = []
        for col, arr, last in ((0, a, self._last_a), (1, b, self._last_b)):
            held = level[:, col]
            past = over[col] >= 0.0
            start = past & np.isnan(held)
            if start.any():
                now = last if measured_kpa is None else np.minimum(last, measured_kpa[:, col])
                held[start] = now[start]
            holding = ~np.isnan(held)
            if holding.any():
                done = arr <= held
                if setpoint_over is not None:
                    done |= setpoint_over[col] < 0.0
                released = holding & (over[col] < -HOLD_RELEASE_BAND_RAD) & done
                held[released] = np.nan
                holding &= ~released
                limit = np.maximum(held - RANGE_BACKOFF_KPA_PER_RAD * np.maximum(over[col], 0.0),
                                   0.0)  # fmt: skip
                np.minimum(arr, np.where(holding, limit, np.inf), out=arr)
            masks.append(holding)
        return masks[0], masks[1]

    def _hold_at_range(self, a: FloatArray, b: FloatArray, angles: FloatArray,
                       measured_kpa: FloatArray | None) -> None:  # fmt: skip
        """At the edge of the patient's range, hold (``angle_soft_limit``)."""
        lim = self.limits
        d = self._setpoint
        held = self._hold(
            a, b, (angles - lim.flexion_limit_rad, -angles - lim.extension_limit_rad),
            None if d is None else (d - lim.flexion_limit_rad, -d - lim.extension_limit_rad),
            measured_kpa, self._range_level,
        )  # fmt: skip
        for col, mask in enumerate(held):
            if mask.any():
                for i in np.flatnonzero(mask & ~self._soft_limit_active[:, col]):
                    message = f"{FINGERS[i]}: at the edge of its range, holding"
                    self._emit(Alarm.ANGLE_SOFT_LIMIT, message, int(i))
            self._soft_limit_active[:, col] = mask

    def _hold_to_prescription(self, a: FloatArray, b: FloatArray, angles: FloatArray,
                              measured_kpa: FloatArray | None, now: float) -> bool:  # fmt: skip
        """Past the prescribed peak or rest by the margin: hold (``overshoot_hold``, as at the
        range's edge), and trip ``overshoot`` if the finger stays past it for
        ``overshoot_hold_s``. Returns whether it tripped."""
        if self._prescription is None:
            return False
        lim = self.limits
        peak, rest = self._prescription
        m = lim.overshoot_margin_rad
        over = (angles - (peak + m), (rest - m) - angles)
        d = self._setpoint
        held = self._hold(a, b, over, None if d is None else (d - (peak + m), (rest - m) - d),
                          measured_kpa, self._prescription_level)  # fmt: skip
        since = self._overshoot_since
        for col, (mask, edge, target) in enumerate(((held[0], "peak", peak),
                                                   (held[1], "rest", rest))):  # fmt: skip
            if mask.any():
                for j in np.flatnonzero(mask & ~self._overshoot_holding[:, col]):
                    i = int(j)
                    self._emit(Alarm.OVERSHOOT_HOLD,
                               f"{FINGERS[i]}: {abs(angles[i] - target[i]):.3f} rad past its "
                               f"prescribed {edge} ({target[i]:.3f} rad), holding", i)  # fmt: skip
            self._overshoot_holding[:, col] = mask
            past = over[col] >= 0.0
            since[~past, col] = np.nan
            since[past & np.isnan(since[:, col]), col] = now
            late = np.flatnonzero(now - since[:, col] >= lim.overshoot_hold_s)
            if late.size:
                i = int(late[0])
                self.trip(Alarm.OVERSHOOT,
                          f"{FINGERS[i]}: still {abs(angles[i] - target[i]):.3f} rad past its "
                          f"prescribed {edge} ({target[i]:.3f} rad) after "
                          f"{lim.overshoot_hold_s:g} s of holding", i)  # fmt: skip
                return True
        return False

    # -- watchdog ----------------------------------------------------------------

    def start_watchdog(self) -> None:
        """Vent from a thread of its own if the loop stops reporting deadlines."""
        if self._watchdog is not None:
            return
        self._last_tick_s = self.clock.now()
        self._watchdog_stop.clear()
        self._watchdog = threading.Thread(target=self._watch, name="safety-watchdog", daemon=True)
        self._watchdog.start()

    def stop_watchdog(self) -> None:
        self._watchdog_stop.set()
        if self._watchdog is not None:
            self._watchdog.join()
            self._watchdog = None

    def _watch(self) -> None:
        limit = self.limits.stall_periods * self.period_s
        while not self._watchdog_stop.wait(self.period_s):
            silent = self.clock.now() - self._last_tick_s
            if silent > limit and not self.faulted:
                self.trip(Alarm.LOOP_STALLED, f"the control loop has not ticked for {silent:.3f} s")

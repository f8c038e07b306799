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
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numba import njit

from hardware.broadcast import Broadcast
from hardware.clock import Clock, MonotonicClock
from hardware.driver import GloveDriver, SensorFrame, SupervisedCommand, claim_issuer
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

_issue = claim_issuer()
"""The one maker of supervised commands (:class:`~hardware.driver.SupervisedCommand`);
only :meth:`SafetySupervisor.command` calls it."""

RANGE_BACKOFF_KPA_PER_RAD = 400.0
"""How much a chamber's pressure is cut per radian beyond the patient's range."""
PUSH_PRESSURE_DROP_KPA = 5.0
"""A chamber whose measured pressure fell more than this over the push window was letting
the finger go (venting), and one more than twice this below its command is still filling:
neither is holding the finger, so no ``patient_push`` (the pump's ripple, about 2 kPa, and
a ramp's lag of a few kPa stay inside)."""
UNPULLED_LEAD_RAD = 0.05
"""How far ahead of its setpoint a finger the plan forbids the glove to pull back counts,
in the oscillation detector's error (:meth:`SafetySupervisor.check_frame`): more than the
±0.042 rad a sine needs to reach the 0.03 rad RMS that trips, so ringing at the threshold
passes whole, and six to ten times the twin's flex-sensor noise (0.005-0.008 rad)."""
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
    PATIENT_PUSH = "patient_push"
    RESET = "reset"
    SOURCE_HOLD = "source_hold"
    SOURCE_RAMP = "source_ramp"
    SOURCE_PAUSE = "source_pause"
    SOURCE_BACK = "source_back"
    PATIENT_RESISTS = "patient_resists"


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
    Alarm.PATIENT_PUSH: AlarmSpec(Priority.MEDIUM, False, "vent that finger for yield_s"),
    Alarm.RESET: AlarmSpec(Priority.LOW, False, "resume from vented"),
    # Mirror mode: the healthy hand's source went quiet, step by step (docs/mirror.md).
    Alarm.SOURCE_HOLD: AlarmSpec(Priority.MEDIUM, False, "hold the last setpoint"),
    Alarm.SOURCE_RAMP: AlarmSpec(Priority.MEDIUM, False, "ramp the setpoint back to rest"),
    Alarm.SOURCE_PAUSE: AlarmSpec(Priority.MEDIUM, False, "pause the session (vented)"),
    Alarm.SOURCE_BACK: AlarmSpec(Priority.LOW, False, "follow the source again"),
    Alarm.PATIENT_RESISTS: AlarmSpec(
        Priority.MEDIUM, False, "vent that finger until the next movement"
    ),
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
        yield_to_push: watch for a patient pushing against the glove (``patient_push``):
            on in assessments and active training, where the patient moves too.
        push_rad, push_window_s: a finger moving this far against its chamber within
            the window ...
        push_min_kpa: ... while that chamber held throughout the window, and is commanded,
            at least this much (and kept its pressure), its command did not fall over the
            window, the other chamber's did not rise and the finger did not slow,
            is the patient pushing against the glove (co-contraction, a spasm) ...
        yield_s: ... and the glove yields: that finger is vented for this long.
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
    oscillation_pressure_kpa: float = 10.0
    overshoot_margin_rad: float = 0.05
    overshoot_hold_s: float = 0.5
    yield_to_push: bool = False
    push_rad: float = 0.1
    push_window_s: float = 0.2
    push_min_kpa: float = 15.0
    yield_s: float = 2.0

    def __post_init__(self) -> None:
        require_finite_in_range(
            "max_a_kpa", self.max_a_kpa, 0.0, CHAMBER_A_MAX_KPA, low_inclusive=False
        )
        require_finite_in_range(
            "max_b_kpa", self.max_b_kpa, 0.0, CHAMBER_B_MAX_KPA, low_inclusive=False
        )
        require_finite_in_range(
            "max_rise_kpa_s", self.max_rise_kpa_s, 0.0, 1e5, low_inclusive=False
        )
        for name in ("flexion_limit_rad", "extension_limit_rad"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (N_FINGERS,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ParameterError(name, f"must be {N_FINGERS} finite angles >= 0 rad")
            object.__setattr__(self, name, arr)
        require_finite_in_range("angle_margin_rad", self.angle_margin_rad, 0.0, 0.5)
        require_finite_in_range("overshoot_margin_rad", self.overshoot_margin_rad, 0.0, 0.5)
        positive = (
            "max_angle_rate_rad_s",
            "jump_tolerance_rad",
            "stuck_s",
            "stuck_command_kpa",
            "stale_s",
            "mismatch_kpa",
            "mismatch_s",
            "oscillation_error_rad",
            "oscillation_pressure_kpa",
            "overshoot_hold_s",
            "push_rad",
            "push_window_s",
            "push_min_kpa",
            "yield_s",
        )
        for name in positive:
            require_finite_in_range(name, getattr(self, name), 0.0, 1e6, low_inclusive=False)
        if self.missed_deadlines < 1 or self.stall_periods < 2:
            raise ParameterError("missed_deadlines", "must be >= 1 (and stall_periods >= 2)")


# Results of _finger_fault, in the order its checks run.
FAULT_NONE = 0
FAULT_NOT_FINITE = 1
FAULT_OUT_OF_RANGE = 2
FAULT_HARD_LIMIT = 3
FAULT_JUMP = 4
FAULT_STUCK = 5
FAULT_MISMATCH = 6


@njit(cache=True)
def _finger_fault(
    angles: FloatArray,
    pressures: FloatArray,
    prev_angles: FloatArray,
    have_prev: bool,
    dt: float,
    now: float,
    hard_flexion: FloatArray,
    hard_extension: FloatArray,
    angle_low: float,
    angle_high: float,
    pressure_low: float,
    pressure_high: float,
    max_rate: float,
    jump_tolerance: float,
    last_a: FloatArray,
    last_b: FloatArray,
    frozen_since: FloatArray,
    frozen_command: FloatArray,
    stuck_s: float,
    stuck_kpa: float,
    mismatch_since: FloatArray,
    mismatch_kpa: float,
    mismatch_s: float,
) -> tuple[int, int]:
    """The per-finger checks of one frame, in order; the first that fails, and on which
    finger: ``(FAULT_..., finger)``, ``(FAULT_NONE, -1)`` if none. Each check looks at every
    finger before the next check runs. Updates the stuck-sensor state (``frozen_since``,
    ``frozen_command``) and the valve state (``mismatch_since``) in place, as the checks
    reach them. Angles rad, pressures ``(5, 2)`` kPa, times s."""
    n = angles.shape[0]
    for i in range(n):
        if not (
            math.isfinite(angles[i])
            and math.isfinite(pressures[i, 0])
            and math.isfinite(pressures[i, 1])
        ):
            return FAULT_NOT_FINITE, i
    for i in range(n):
        a = angles[i]
        if a < angle_low or a > angle_high:
            return FAULT_OUT_OF_RANGE, i
        for c in range(2):
            if pressures[i, c] < pressure_low or pressures[i, c] > pressure_high:
                return FAULT_OUT_OF_RANGE, i
    for i in range(n):
        if angles[i] > hard_flexion[i] or -angles[i] > hard_extension[i]:
            return FAULT_HARD_LIMIT, i
    if not have_prev:
        return FAULT_NONE, -1
    allowed = max_rate * max(dt, 0.0) + jump_tolerance
    for i in range(n):
        if abs(angles[i] - prev_angles[i]) > allowed:
            return FAULT_JUMP, i
    # Stuck: bit-identical readings while the command for this finger moved.
    for i in range(n):
        if angles[i] - prev_angles[i] != 0.0 or math.isnan(frozen_since[i]):
            frozen_since[i] = now
            frozen_command[i, 0] = last_a[i]
            frozen_command[i, 1] = last_b[i]
    for i in range(n):
        moved = max(abs(last_a[i] - frozen_command[i, 0]), abs(last_b[i] - frozen_command[i, 1]))
        if now - frozen_since[i] >= stuck_s and moved >= stuck_kpa:
            return FAULT_STUCK, i
    # Valves: each chamber's measured pressure must follow its command.
    for i in range(n):
        for c in range(2):
            command = last_a[i] if c == 0 else last_b[i]
            if abs(pressures[i, c] - command) > mismatch_kpa:
                if math.isnan(mismatch_since[i, c]):
                    mismatch_since[i, c] = now
            else:
                mismatch_since[i, c] = math.nan
    for i in range(n):
        if now - mismatch_since[i, 0] >= mismatch_s or now - mismatch_since[i, 1] >= mismatch_s:
            return FAULT_MISMATCH, i
    return FAULT_NONE, -1


COMMAND_OK = 0
COMMAND_CAPPED = 1
COMMAND_NOT_FINITE = 2


@njit(cache=True)
def _cap_and_rise(
    a: FloatArray,
    b: FloatArray,
    last_a: FloatArray,
    last_b: FloatArray,
    max_a: float,
    max_b: float,
    rise: float,
) -> int:
    """Chamber pressures ``a``, ``b`` (kPa) clipped to ``[0, cap]`` and to at most ``rise``
    above the last command, in place. Returns ``COMMAND_NOT_FINITE`` (nothing changed) if
    any is NaN or infinite, else ``COMMAND_CAPPED`` if any was above its cap, else
    ``COMMAND_OK``."""
    for i in range(a.shape[0]):
        if not (math.isfinite(a[i]) and math.isfinite(b[i])):
            return COMMAND_NOT_FINITE
    capped = False
    for i in range(a.shape[0]):
        capped = capped or a[i] > max_a or b[i] > max_b
        a[i] = min(max(a[i], 0.0), max_a, last_a[i] + rise)
        b[i] = min(max(b[i], 0.0), max_b, last_b[i] + rise)
    return COMMAND_CAPPED if capped else COMMAND_OK


@njit(cache=True)
def _hold_kernel(
    a: FloatArray,
    b: FloatArray,
    last_a: FloatArray,
    last_b: FloatArray,
    angles: FloatArray,
    upper: FloatArray,
    lower: FloatArray,
    setpoint: FloatArray,
    measured: FloatArray,
    level: FloatArray,
    holding: np.ndarray,
    since: FloatArray,
    now: float,
    hold_s: float,
    backoff: float,
    band: float,
) -> int:
    """Hold pressure in the direction of an edge a finger reached, in place on ``a``, ``b``.

    Chamber A holds at the flexion edge ``upper``, chamber B at the extension edge
    ``lower`` (``(5,)`` rad). At the edge the chamber's pressure is held at a *level*
    (``level`` ``(5, 2)``, NaN where not holding): what was last commanded, or less if the
    chamber holds less now (``measured``, NaN where unknown). Past the edge the command is
    the level less ``backoff`` kPa per rad beyond it, so the finger comes back. The hold is
    released once the finger is back inside by ``band`` rad (clear of sensor noise: no
    chatter at the edge) and either the controller asks for no more than the level or the
    setpoint (NaN: unknown) is inside the edge: a controller still pushing towards a setpoint
    past the edge is held where the finger came to rest, instead of being let through and
    held again at each crossing (a limit cycle of about 2.3 Hz with every controller,
    docs/safety.md). ``holding`` gets which chambers are held. ``since`` times how long each
    finger has been past each edge; returns the first channel (``chamber·5 + finger``) past
    it for ``hold_s``, or -1."""
    late = -1
    for c in range(2):
        arr = a if c == 0 else b
        last = last_a if c == 0 else last_b
        for i in range(angles.shape[0]):
            over = angles[i] - upper[i] if c == 0 else lower[i] - angles[i]
            setpoint_over = setpoint[i] - upper[i] if c == 0 else lower[i] - setpoint[i]
            held = level[i, c]
            past = over >= 0.0
            if past and math.isnan(held):
                m = measured[i, c]
                held = last[i] if math.isnan(m) else min(last[i], m)
            if not math.isnan(held) and over < -band and (arr[i] <= held or setpoint_over < 0.0):
                held = math.nan
            level[i, c] = held
            holding[i, c] = not math.isnan(held)
            if holding[i, c]:
                arr[i] = min(arr[i], max(held - backoff * max(over, 0.0), 0.0))
            if not past:
                since[i, c] = math.nan
            elif math.isnan(since[i, c]):
                since[i, c] = now
            if late < 0 and now - since[i, c] >= hold_s:
                late = c * angles.shape[0] + i
    return late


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
            np.concatenate(
                [
                    np.full(N_FINGERS, lim.oscillation_error_rad),
                    np.full(2 * N_FINGERS, lim.oscillation_pressure_kpa),
                ]
            ),
            period_s,
        )
        self._watched = np.full(3 * N_FINGERS, np.nan)
        self._hard_flexion = lim.flexion_limit_rad + lim.angle_margin_rad
        self._hard_extension = lim.extension_limit_rad + lim.angle_margin_rad
        self._no_angles = np.zeros(N_FINGERS)
        self._lowest_extension = -lim.extension_limit_rad
        self._no_setpoint = np.full(N_FINGERS, math.nan)
        self._no_pressures = np.full((N_FINGERS, 2), math.nan)
        self._no_timer = np.full((N_FINGERS, 2), math.nan)
        self._prescription_edges = (self._no_setpoint, self._no_setpoint)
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
        self._range_holding = np.zeros((N_FINGERS, 2), dtype=bool)
        self._range_level = np.full((N_FINGERS, 2), math.nan)
        self._overshoot_holding = np.zeros((N_FINGERS, 2), dtype=bool)
        self._overshoot_held = np.zeros((N_FINGERS, 2), dtype=bool)
        self._prescription_level = np.full((N_FINGERS, 2), math.nan)
        self._overshoot_since = np.full((N_FINGERS, 2), math.nan)
        self._setpoint: FloatArray | None = None
        window = max(round(self.limits.push_window_s / self.period_s), 1) + 1
        # angle, sent A, sent B, measured A, measured B
        self._push_history = np.full((window, N_FINGERS, 5), np.nan)
        self._push_next = 0
        self._yield_until = np.full(N_FINGERS, -math.inf)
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
            m = self.limits.overshoot_margin_rad
            self._prescription_edges = (peak + m, rest - m)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the per-period kernels, on copies: a cold
        cache would make the control loop's first period late. Changes nothing."""
        zeros = np.zeros(N_FINGERS)
        pressures = np.zeros((N_FINGERS, 2))
        nan2 = np.full((N_FINGERS, 2), math.nan)
        _finger_fault(
            zeros,
            pressures,
            zeros,
            True,
            self.period_s,
            0.0,
            zeros + 1.0,
            zeros + 1.0,
            -1.0,
            1.0,
            -1.0,
            1.0,
            1.0,
            1.0,
            zeros,
            zeros,
            np.full(N_FINGERS, math.nan),
            pressures.copy(),
            1.0,
            1.0,
            nan2.copy(),
            1.0,
            1.0,
        )
        _cap_and_rise(zeros.copy(), zeros.copy(), zeros, zeros, 1.0, 1.0, 1.0)
        _hold_kernel(
            zeros.copy(),
            zeros.copy(),
            zeros,
            zeros,
            zeros,
            zeros + 1.0,
            zeros - 1.0,
            zeros,
            nan2,
            nan2.copy(),
            np.zeros((N_FINGERS, 2), dtype=np.bool_),
            nan2.copy(),
            0.0,
            math.inf,
            1.0,
            1.0,
        )
        self._oscillation.warm_up()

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
                self.trip(
                    Alarm.DEADLINE_MISSED,
                    f"{self._missed_in_row} control deadlines missed in a row",
                )

    def check_frame(
        self,
        frame: SensorFrame,
        desired_rad: FloatArray | None = None,
        plan_ceilings_kpa: tuple[FloatArray, FloatArray] | None = None,
    ) -> bool:
        """Plausibility of one frame, and of the tracking that led to it (``oscillation``,
        given ``desired_rad`` ``(5,)``, the period's setpoint); a failure trips. Returns
        whether all is well.

        ``plan_ceilings_kpa`` are the most the plan lets the controller command of
        chambers A and B this period, ``(5,)`` each (active training's assist-as-needed;
        ``None``: no ceiling). Where the plan vents a finger (both zero) no loop runs
        through the glove and its error is not watched, as a vented chamber's pressure is
        not: its channel starts over, at rest, once the plan drives it again. Where it
        forbids chamber B (the grasp: the glove never pulls against the patient), a
        patient closing faster than the setpoint leaves an error the glove cannot act on,
        as large as the movement (0.8 rad on the twin) and as slow, whose swing the
        high-pass lets through in part: that finger counts as at most
        :data:`UNPULLED_LEAD_RAD` ahead. An error behind the setpoint, which the glove
        acts on, is watched whole.

        Its per-finger checks are compiled (numba), as are :meth:`command`'s caps, rise
        limit and holds: both run every period, up to 1 kHz.
        """
        lim = self.limits
        now = self.clock.now()
        angles = np.ascontiguousarray(frame.angles_rad, dtype=np.float64)
        pressures = np.ascontiguousarray(frame.pressures_kpa, dtype=np.float64)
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
                self._check_oscillation(angles, pressures, desired_rad, plan_ceilings_kpa)
            if new:
                self._prev = frame
            return not self.faulted

    def _check_oscillation(
        self,
        angles: FloatArray,
        pressures: FloatArray,
        desired_rad: FloatArray | None,
        plan_ceilings_kpa: tuple[FloatArray, FloatArray] | None,
    ) -> None:
        """Feed the detector one sample: each finger's error (when the setpoint is known)
        and each driven chamber's pressure; trip on the first channel that oscillates.

        A vented chamber (last command zero) is not watched: its pressure decays by itself,
        and a vent from 180 kPa would read as a large swing; it is watched again, from
        rest, once it is driven."""
        w = self._watched
        if desired_rad is None:
            w[:N_FINGERS] = np.nan
        else:
            error = w[:N_FINGERS]
            np.subtract(desired_rad, angles, out=error)
            if plan_ceilings_kpa is not None:
                ceiling_a, ceiling_b = plan_ceilings_kpa
                unpulled = np.asarray(ceiling_b) <= 0.0
                error[:] = np.where(unpulled, np.maximum(error, -UNPULLED_LEAD_RAD), error)
                error[unpulled & (np.asarray(ceiling_a) <= 0.0)] = np.nan
        w[N_FINGERS : 2 * N_FINGERS] = np.where(self._last_a > 0.0, pressures[:, 0], np.nan)
        w[2 * N_FINGERS :] = np.where(self._last_b > 0.0, pressures[:, 1], np.nan)
        if not self._oscillation.update(w):
            return
        det = self._oscillation
        c = int(np.flatnonzero(det.tripped)[0])
        finger, kind = c % N_FINGERS, c // N_FINGERS
        what = ("tracking error", "chamber A pressure", "chamber B pressure")[kind]
        unit, limit = (
            ("rad", self.limits.oscillation_error_rad)
            if kind == 0
            else ("kPa", self.limits.oscillation_pressure_kpa)
        )
        self.trip(
            Alarm.OSCILLATION,
            f"{FINGERS[finger]}: {what} oscillating at {det.frequency_hz(c):.1f} Hz, "
            f"±{det.amplitude(c):.3g} {unit} (more than {limit:g} {unit} RMS above 1 Hz "
            f"for {WINDOW_BLOCKS * BLOCK_S:g} s)",
            finger,
        )

    def _check_fingers(
        self,
        angles: FloatArray,
        pressures: FloatArray,
        prev: SensorFrame | None,
        frame: SensorFrame,
        now: float,
    ) -> None:
        """The per-finger checks of the alarm table, in one compiled call
        (:func:`_finger_fault`); the first finger failing the first check trips."""
        lim = self.limits
        prev_angles = (
            self._no_angles if prev is None else np.ascontiguousarray(prev.angles_rad, np.float64)
        )
        dt = 0.0 if prev is None else frame.timestamp_s - prev.timestamp_s
        lo, hi = lim.angle_bounds_rad
        plo, phi = lim.pressure_bounds_kpa
        code, i = _finger_fault(
            angles,
            pressures,
            prev_angles,
            prev is not None,
            dt,
            now,
            self._hard_flexion,
            self._hard_extension,
            lo,
            hi,
            plo,
            phi,
            lim.max_angle_rate_rad_s,
            lim.jump_tolerance_rad,
            self._last_a,
            self._last_b,
            self._frozen_since,
            self._frozen_command,
            lim.stuck_s,
            lim.stuck_command_kpa,
            self._mismatch_since,
            lim.mismatch_kpa,
            lim.mismatch_s,
        )
        if code == FAULT_NONE:
            return
        alarm, message = {
            FAULT_NOT_FINITE: (Alarm.SENSOR_NOT_FINITE, "sensor reads NaN or infinity"),
            FAULT_OUT_OF_RANGE: (
                Alarm.SENSOR_OUT_OF_RANGE,
                f"reading {angles[i]:.3f} rad, {pressures[i]} kPa is implausible",
            ),
            FAULT_HARD_LIMIT: (
                Alarm.ANGLE_HARD_LIMIT,
                f"{angles[i]:.3f} rad is beyond the range plus margin",
            ),
            FAULT_JUMP: (
                Alarm.SENSOR_JUMP,
                f"angle jumped {angles[i] - prev_angles[i]:+.3f} rad in {dt * 1e3:.1f} ms",
            ),
            FAULT_STUCK: (
                Alarm.SENSOR_STUCK,
                f"reading frozen at {angles[i]:.3f} rad for "
                f"{now - self._frozen_since[i]:.2f} s while the command moved",
            ),
            FAULT_MISMATCH: (
                Alarm.PRESSURE_MISMATCH,
                f"chambers read {pressures[i]} kPa against "
                f"{np.array([self._last_a[i], self._last_b[i]])} commanded for "
                f"{lim.mismatch_s:g} s",
            ),
        }[code]
        self.trip(alarm, f"{FINGERS[i]}: {message}", i)

    def command(
        self,
        pressure_a_kpa: FloatArray,
        pressure_b_kpa: FloatArray,
        angles_rad: FloatArray,
        measured_kpa: FloatArray | None = None,
    ) -> SupervisedCommand | None:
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
            a = np.array(pressure_a_kpa, dtype=np.float64)
            b = np.array(pressure_b_kpa, dtype=np.float64)
            if a.shape != (N_FINGERS,) or b.shape != (N_FINGERS,):
                raise ValueError(f"pressure commands must be {N_FINGERS} per chamber, kPa")
            since = self.period_s if self._last_command_s is None else now - self._last_command_s
            rise = lim.max_rise_kpa_s * max(since, self.period_s)
            outcome = _cap_and_rise(
                a, b, self._last_a, self._last_b, lim.max_a_kpa, lim.max_b_kpa, rise
            )
            if outcome == COMMAND_NOT_FINITE:
                self.trip(Alarm.COMMAND_NOT_FINITE, "the controller asked for NaN or infinity")
                return None
            capped = outcome == COMMAND_CAPPED
            if capped and not self._capping:
                self._emit(Alarm.PRESSURE_CAPPED, "a command above the cap was clipped")
            self._capping = capped
            angles = np.ascontiguousarray(angles_rad, dtype=np.float64)
            self._hold_at_range(a, b, angles, measured_kpa, now)
            if self._hold_to_prescription(a, b, angles, measured_kpa, now):
                return None
            if lim.yield_to_push:
                self._yield_to_push(a, b, angles, measured_kpa, now)
            command = _issue(a, b)
            try:
                self.driver.send(command)
            except HardwareError as exc:
                # A failed write is a lost link, not a crash of the control loop.
                self.link_lost(str(exc))
                return None
            self._last_a, self._last_b = a, b
            self._last_command_s = now
            return command

    def _hold(
        self,
        a: FloatArray,
        b: FloatArray,
        angles: FloatArray,
        upper: FloatArray,
        lower: FloatArray,
        measured_kpa: FloatArray | None,
        level: FloatArray,
        holding: np.ndarray,
        now: float,
        since: FloatArray | None = None,
        hold_s: float = math.inf,
    ) -> int:
        """Hold pressure at the edges ``upper`` (flexion, chamber A) and ``lower`` (extension,
        chamber B), ``(5,)`` rad, in place on ``a`` and ``b``: :func:`_hold_kernel`, with this
        period's setpoint. Returns :func:`_hold_kernel`'s late channel (-1 for none)."""
        setpoint = self._no_setpoint if self._setpoint is None else self._setpoint
        measured = self._no_pressures if measured_kpa is None else measured_kpa
        timer = self._no_timer if since is None else since
        late = _hold_kernel(
            a,
            b,
            self._last_a,
            self._last_b,
            angles,
            upper,
            lower,
            setpoint,
            np.ascontiguousarray(measured, dtype=np.float64),
            level,
            holding,
            timer,
            now,
            hold_s,
            RANGE_BACKOFF_KPA_PER_RAD,
            HOLD_RELEASE_BAND_RAD,
        )
        return int(late)

    def _hold_at_range(
        self,
        a: FloatArray,
        b: FloatArray,
        angles: FloatArray,
        measured_kpa: FloatArray | None,
        now: float,
    ) -> None:
        """At the edge of the patient's range, hold (``angle_soft_limit``)."""
        lim = self.limits
        held = self._range_holding
        self._hold(
            a,
            b,
            angles,
            lim.flexion_limit_rad,
            self._lowest_extension,
            measured_kpa,
            self._range_level,
            held,
            now,
        )
        new = held & ~self._soft_limit_active
        if new.any():
            for _, j in zip(*np.nonzero(new.T), strict=True):  # chamber A's first, as B's
                i = int(j)
                self._emit(
                    Alarm.ANGLE_SOFT_LIMIT, f"{FINGERS[i]}: at the edge of its range, holding", i
                )
        self._soft_limit_active[:] = held

    def _hold_to_prescription(
        self,
        a: FloatArray,
        b: FloatArray,
        angles: FloatArray,
        measured_kpa: FloatArray | None,
        now: float,
    ) -> bool:
        """Past the prescribed peak or rest by the margin: hold (``overshoot_hold``, as at the
        range's edge), and trip ``overshoot`` if the finger stays past it for
        ``overshoot_hold_s``. Returns whether it tripped."""
        if self._prescription is None:
            return False
        lim = self.limits
        peak, rest = self._prescription
        upper, lower = self._prescription_edges
        held = self._overshoot_held
        late = self._hold(
            a,
            b,
            angles,
            upper,
            lower,
            measured_kpa,
            self._prescription_level,
            held,
            now,
            self._overshoot_since,
            lim.overshoot_hold_s,
        )
        new = held & ~self._overshoot_holding
        if new.any():
            for col, j in zip(*np.nonzero(new.T), strict=True):
                i = int(j)
                edge, target = ("peak", peak) if col == 0 else ("rest", rest)
                self._emit(
                    Alarm.OVERSHOOT_HOLD,
                    f"{FINGERS[i]}: {abs(angles[i] - target[i]):.3f} rad past its "
                    f"prescribed {edge} ({target[i]:.3f} rad), holding",
                    i,
                )
        self._overshoot_holding[:] = held
        if late < 0:
            return False
        col, i = divmod(late, N_FINGERS)
        edge, target = ("peak", peak) if col == 0 else ("rest", rest)
        self.trip(
            Alarm.OVERSHOOT,
            f"{FINGERS[i]}: still {abs(angles[i] - target[i]):.3f} rad past its "
            f"prescribed {edge} ({target[i]:.3f} rad) after "
            f"{lim.overshoot_hold_s:g} s of holding",
            i,
        )
        return True

    @property
    def yielding(self) -> np.ndarray:
        """Per finger, whether the glove is yielding to the patient now (``patient_push``)."""
        with self._lock:
            return np.asarray(self.clock.now() < self._yield_until)

    def _yield_to_push(
        self,
        a: FloatArray,
        b: FloatArray,
        angles: FloatArray,
        measured_kpa: FloatArray | None,
        now: float,
    ) -> None:
        """A patient pushing against the glove makes it yield: vent that finger (in place
        on ``a``, ``b``) for ``yield_s``, rather than fight (``patient_push``).

        Pushing: over the last ``push_window_s`` the finger moved ``push_rad`` against a
        chamber (extending against chamber A, flexing against chamber B) that

        * held at least ``push_min_kpa`` throughout and is commanded at least that much,
        * kept its pressure: it fell by no more than :data:`PUSH_PRESSURE_DROP_KPA`, and
          holds what it is commanded, less twice that (a chamber still filling is the glove
          acting: a controller braking a movement it made),
        * and whose command did not fall, while the other chamber's did not rise,

        and the finger moved no slower in the window's second half than in its first. A
        pressure the glove lowered or is still venting, the other chamber driving, or the
        glove braking a movement it made (the finger slows) explains such a movement;
        nothing but the patient explains this one.
        """
        lim = self.limits
        hist = self._push_history
        oldest = hist[self._push_next]  # the window's start (NaN until it has filled)
        middle = hist[(self._push_next + hist.shape[0] // 2) % hist.shape[0], :, 0]
        measured = np.zeros((N_FINGERS, 2)) if measured_kpa is None else np.asarray(measured_kpa)
        moved = angles - oldest[:, 0]
        recent, earlier = angles - middle, middle - oldest[:, 0]
        with np.errstate(invalid="ignore"):
            lowest = np.minimum(np.min(hist[:, :, 3:], axis=0), measured)
            sent = np.column_stack([a, b])
            held = (
                (np.minimum(lowest, sent) >= lim.push_min_kpa)
                & (measured >= oldest[:, 3:] - PUSH_PRESSURE_DROP_KPA)  # not venting
                & (measured >= sent - PUSH_PRESSURE_DROP_KPA * 2)  # nor still filling
            )
            against_a = (
                (moved <= -lim.push_rad)
                & (recent <= earlier)
                & held[:, 0]
                & (a >= oldest[:, 1])
                & (b <= oldest[:, 2])
            )
            against_b = (
                (moved >= lim.push_rad)
                & (recent >= earlier)
                & held[:, 1]
                & (b >= oldest[:, 2])
                & (a <= oldest[:, 1])
            )
        pushing = (against_a | against_b) & (now >= self._yield_until)
        for i in np.flatnonzero(pushing):
            chamber = "A" if against_a[i] else "B"
            self._emit(
                Alarm.PATIENT_PUSH,
                f"{FINGERS[i]}: the patient pushed {abs(moved[i]):.2f} rad against "
                f"chamber {chamber} ({measured[i, 0 if chamber == 'A' else 1]:.0f} kPa) "
                f"in {lim.push_window_s:g} s; venting that finger for "
                f"{lim.yield_s:g} s",
                int(i),
            )
        self._yield_until[pushing] = now + lim.yield_s
        yielding = now < self._yield_until
        a[yielding] = 0.0
        b[yielding] = 0.0
        hist[self._push_next, :, 0] = angles
        hist[self._push_next, :, 1] = a
        hist[self._push_next, :, 2] = b
        hist[self._push_next, :, 3:] = measured
        self._push_next = (self._push_next + 1) % hist.shape[0]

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

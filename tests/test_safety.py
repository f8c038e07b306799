"""The alarm table of docs/safety.md: each fault, injected, ends in the safe state in time
and stays there until a person resets. And no command above a cap ever reaches a driver."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import butter, sosfilt

from hardware.clock import MonotonicClock, VirtualClock
from hardware.config import FaultSpec, SimulatedGloveConfig
from hardware.driver import SensorFrame, SupervisedCommand
from hardware.errors import DeviceLinkError
from hardware.loop import ControlLoop
from hardware.safety import Alarm, SafetyLimits, SafetySupervisor
from pamcore.exceptions import ParameterError
from pamcore.parameters import N_FINGERS
from pamcore.trajectories import PassiveTrajectory
from tests.hardware_helpers import RecordingGlove, Rig, make_rig, vented

PERIOD = 0.01


def tripped_at(rig: Rig, alarm: Alarm) -> float:
    """Time of the first event of ``alarm``; fails the test if it never came."""
    for e in rig.supervisor.history:
        if e.alarm is alarm:
            return e.timestamp_s
    raise AssertionError(
        f"{alarm} never raised; history: {[e.alarm for e in rig.supervisor.history]}"
    )


def assert_latched_safe(rig: Rig, alarm: Alarm, seconds: float = 1.0) -> None:
    """Latched on ``alarm``, vented, and nothing sent for ``seconds`` more."""
    assert rig.supervisor.faulted and rig.supervisor.fault is not None
    assert rig.supervisor.fault.alarm is alarm
    sent_before = len(rig.glove.sent)
    rig.run(seconds)
    assert len(rig.glove.sent) == sent_before
    assert vented(rig.glove)
    assert rig.supervisor.faulted


@pytest.mark.parametrize(
    ("fault", "alarm", "within_s"),
    [
        (
            FaultSpec(kind="sensor_dropout", start_s=2.0, duration_s=0.2),
            Alarm.SENSOR_NOT_FINITE,
            PERIOD,
        ),
        (
            FaultSpec(kind="noise_spike", start_s=2.0, duration_s=0.05, magnitude=0.5),
            Alarm.SENSOR_JUMP,
            PERIOD,
        ),
        (
            FaultSpec(kind="noise_spike", start_s=2.0, duration_s=0.05, magnitude=3.0),
            Alarm.SENSOR_OUT_OF_RANGE,
            PERIOD,
        ),
        (FaultSpec(kind="disconnect", start_s=2.0, duration_s=0.5), Alarm.LINK_LOST, PERIOD),
        (FaultSpec(kind="stuck_sensor", start_s=0.5), Alarm.SENSOR_STUCK, 2.0),
        (FaultSpec(kind="stuck_valve", start_s=0.3), Alarm.PRESSURE_MISMATCH, 3.0),
        (FaultSpec(kind="leaking_valve", start_s=0.3, magnitude=0.6), Alarm.PRESSURE_MISMATCH, 3.0),
    ],
    ids=lambda v: getattr(v, "kind", getattr(v, "value", str(v))),
)
def test_injected_fault_ends_in_safe_state_and_latches(
    fault: FaultSpec, alarm: Alarm, within_s: float
) -> None:
    rig = make_rig([fault])
    rig.run(fault.start_s + within_s + 2 * PERIOD)
    assert tripped_at(rig, alarm) - fault.start_s <= within_s + PERIOD
    assert_latched_safe(rig, alarm)


def test_no_fault_no_alarm_over_a_whole_passive_cycle() -> None:
    rig = make_rig()
    samples = rig.run(6.0)
    assert not rig.supervisor.faulted
    assert {e.alarm for e in rig.supervisor.history} <= {Alarm.ANGLE_SOFT_LIMIT}
    assert max(np.max(s.command_a_kpa) for s in samples) > 50.0  # it really moved


def test_nothing_restarts_by_itself_and_reset_needs_a_person() -> None:
    rig = make_rig([FaultSpec(kind="sensor_dropout", start_s=1.0, duration_s=0.05)])
    rig.run(3.0)  # the dropout is long over
    assert rig.supervisor.faulted and vented(rig.glove)
    with pytest.raises(ValueError, match="name"):
        rig.supervisor.reset("  ")
    assert rig.supervisor.faulted
    rig.supervisor.reset("therapist A. Example")
    assert not rig.supervisor.faulted
    sent = len(rig.glove.sent)
    rig.run(1.0)
    assert len(rig.glove.sent) > sent  # commands flow again, from zero
    first = rig.glove.sent[sent]
    assert np.all(first.pressure_a_kpa <= 600.0 * PERIOD + 1e-9)
    assert rig.supervisor.history[-1].alarm in {Alarm.RESET, Alarm.ANGLE_SOFT_LIMIT}


class FrozenGlove(RecordingGlove):
    """Repeats its last frame after ``freeze_s``, or reports unhealthy after it."""

    def __init__(self, *args: object, freeze_s: float, unhealthy: bool = False) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        self.freeze_s = freeze_s
        self.unhealthy = unhealthy
        self._last: SensorFrame | None = None

    def read_frame(self) -> SensorFrame:
        if self._last is not None and self.elapsed_s() >= self.freeze_s:
            if self.unhealthy:
                f = super().read_frame()
                return SensorFrame(f.timestamp_s, f.sequence, f.angles_rad, f.pressures_kpa, False)
            return self._last
        self._last = super().read_frame()
        return self._last


@pytest.mark.parametrize(
    ("unhealthy", "alarm", "within_s"),
    [(False, Alarm.FRAME_STALE, 0.05 + PERIOD), (True, Alarm.DEVICE_UNHEALTHY, PERIOD)],
)
def test_stale_or_unhealthy_frames_trip(unhealthy: bool, alarm: Alarm, within_s: float) -> None:
    rig = make_rig()
    glove = FrozenGlove(SimulatedGloveConfig(), rig.clock, freeze_s=1.0, unhealthy=unhealthy)
    glove.connect()
    rig.glove = glove
    rig.supervisor.driver = glove
    rig.loop.driver = glove
    rig.run(1.5)
    assert tripped_at(rig, alarm) - 1.0 <= within_s + PERIOD
    assert_latched_safe(rig, alarm)


def test_missed_deadlines_trip_the_watchdog() -> None:
    rig = make_rig()

    class SlowGlove(RecordingGlove):
        def read_frame(self) -> SensorFrame:
            if self.elapsed_s() > 1.0:
                rig.clock.advance(2.5 * PERIOD)  # each read now takes 2.5 periods
            return super().read_frame()

    glove = SlowGlove(SimulatedGloveConfig(), rig.clock)
    glove.connect()
    rig.glove = rig.supervisor.driver = rig.loop.driver = glove
    rig.run(1.5)
    assert tripped_at(rig, Alarm.DEADLINE_MISSED) - 1.0 <= 4 * 3.5 * PERIOD
    assert rig.loop.timing().missed >= 3


def test_a_failed_write_is_a_lost_link_and_the_loop_carries_on() -> None:
    rig = make_rig()

    class BrokenWrites(RecordingGlove):
        def send(self, command: SupervisedCommand) -> None:
            if self.elapsed_s() > 1.0:
                raise DeviceLinkError("serial glove: write failed: Write timeout")
            super().send(command)

    glove = BrokenWrites(SimulatedGloveConfig(), rig.clock)
    glove.connect()
    rig.glove = rig.supervisor.driver = rig.loop.driver = glove
    samples = rig.run(2.0)
    assert len(samples) == 200  # the loop kept every period
    assert tripped_at(rig, Alarm.LINK_LOST) - 1.0 <= 2 * PERIOD
    assert vented(glove) and samples[-1].safety_state == "faulted"


def test_command_not_finite_trips() -> None:
    rig = make_rig()
    rig.run(0.5)
    bad = np.full(N_FINGERS, 10.0)
    bad[3] = np.nan
    assert rig.supervisor.command(bad, np.zeros(N_FINGERS), np.zeros(N_FINGERS)) is None
    assert rig.supervisor.fault is not None
    assert rig.supervisor.fault.alarm is Alarm.COMMAND_NOT_FINITE
    assert vented(rig.glove)


@pytest.mark.parametrize("controller", ["pid", "fuzzy-pid", "bpnn", "pamdash"])
def test_soft_limit_holds_an_overshoot_inside_range_plus_margin(controller: str) -> None:
    """The trajectory asks for just past the range: the edge holds inside range + margin, the
    hard limit never trips, and a controller that keeps pushing is held where the finger
    came to rest, without ringing (the hold used to release and re-engage at each crossing,
    a 2.3 Hz limit cycle with every controller that the oscillation alarm then vented).
    ``rbfnno-ff`` is not among them: it rings in chamber A by itself, before the edge, and
    is vented for that (docs/safety.md)."""
    flex = np.full(N_FINGERS, 0.6)
    just_past = PassiveTrajectory(np.full(N_FINGERS, 0.66), period_s=6.0)
    rig = make_rig(
        limits=SafetyLimits(flexion_limit_rad=flex), trajectory=just_past, controller=controller
    )
    samples = rig.run(18.0)
    measured = np.array([s.measured_rad for s in samples])
    assert np.all(measured.max(axis=0) < flex + 0.15)
    assert np.all(measured.max(axis=0) > flex - 0.05)  # it did reach the edge
    assert any(e.alarm is Alarm.ANGLE_SOFT_LIMIT for e in rig.supervisor.history)
    assert not rig.supervisor.faulted, rig.supervisor.fault
    # Held, not ringing: at most two hold episodes per finger and cycle (at the edge; again
    # once the setpoint is back inside and the controller brings the finger to the edge).
    holds = [e.finger for e in rig.supervisor.history if e.alarm is Alarm.ANGLE_SOFT_LIMIT]
    assert max(holds.count(f) for f in set(holds)) <= 2 * 3
    # Within a hold the finger stays put: the 1 Hz high-passed error there is sensor noise.
    near = np.abs(measured - flex) < 0.05
    high = sosfilt(butter(2, 1.0, "highpass", fs=1.0 / PERIOD, output="sos"), measured, axis=0)
    assert np.sqrt(np.mean(high[near] ** 2)) < 0.015


def test_the_hold_keeps_a_trajectory_far_past_the_range_inside_range_plus_margin() -> None:
    """A trajectory to 1.2 rad on a 0.6 rad range: the hold stops the finger inside the
    hard limit's margin and keeps it there, cycle after cycle, with nothing latched. With
    the product's controller: the plain PID winds its integral up against the hold, and its
    little finger's chamber A then hunts at 1.5 Hz on the way down, which the oscillation
    alarm vents (docs/safety.md)."""
    rig = make_rig(
        limits=SafetyLimits(flexion_limit_rad=np.full(N_FINGERS, 0.6)), controller="pamdash"
    )
    samples = rig.run(20.0)
    peak = np.max([s.measured_rad for s in samples], axis=0)
    assert np.all(peak < 0.6 + 0.15)
    assert not rig.supervisor.faulted, rig.supervisor.fault


def test_hard_limit_trips_when_driven_far_beyond_the_range() -> None:
    """The hard limit is the backstop for what the hold cannot stop: index's chamber-A valve
    sticks while driving the finger up towards a 0.6 rad edge (the trajectory asks 1.2 rad),
    the finger flexes past the range plus margin, and the hard limit trips, before the
    stuck valve's pressure mismatch would."""
    stuck = FaultSpec(kind="stuck_valve", start_s=2.5, finger=1)
    rig = make_rig([stuck], SafetyLimits(flexion_limit_rad=np.full(N_FINGERS, 0.6)))
    rig.run(6.0)
    assert rig.supervisor.fault is not None
    assert rig.supervisor.fault.alarm is Alarm.ANGLE_HARD_LIMIT
    assert rig.supervisor.fault.finger == "index"
    assert_latched_safe(rig, Alarm.ANGLE_HARD_LIMIT)


def realtime_loop(glove: RecordingGlove) -> tuple[SafetySupervisor, ControlLoop]:
    """A started real-time loop on ``glove`` (which must use a MonotonicClock)."""
    glove.connect()
    clock = glove.clock
    sup = SafetySupervisor(glove, clock=clock)
    controller = make_rig().loop.controller
    loop = ControlLoop(glove, controller, PassiveTrajectory(period_s=4.0), sup, PERIOD, clock)
    loop.start()
    return sup, loop


@pytest.mark.realtime
def test_emergency_stop_from_another_thread_vents_within_one_period() -> None:
    glove = RecordingGlove(SimulatedGloveConfig(), MonotonicClock())  # type: ignore[arg-type]
    sup, loop = realtime_loop(glove)
    try:
        time.sleep(1.0)
        assert not vented(glove)
        stopper = threading.Thread(target=sup.emergency_stop, args=("test button",))
        start = time.perf_counter()
        stopper.start()
        while not vented(glove):
            assert time.perf_counter() - start < PERIOD
        stopper.join()
        time.sleep(0.2)
        assert sup.fault is not None and sup.fault.alarm is Alarm.EMERGENCY_STOP
        assert vented(glove)
    finally:
        loop.stop()


@pytest.mark.realtime
def test_loop_stall_is_caught_by_the_watchdog_thread() -> None:
    clock = MonotonicClock()
    stall = threading.Event()

    class StallingGlove(RecordingGlove):
        def read_frame(self) -> SensorFrame:
            if stall.is_set():
                stall.clear()
                time.sleep(0.3)  # the loop hangs here
            return super().read_frame()

    glove = StallingGlove(SimulatedGloveConfig(), clock)  # type: ignore[arg-type]
    sup, loop = realtime_loop(glove)
    try:
        time.sleep(0.5)
        stall.set()
        time.sleep(0.15)
        assert sup.fault is not None and sup.fault.alarm is Alarm.LOOP_STALLED
        assert vented(glove)
    finally:
        loop.stop()


ANY = st.floats(allow_nan=True, allow_infinity=True, width=64)
PRESSURES = st.lists(st.one_of(st.floats(-1e3, 1e3), ANY), min_size=N_FINGERS, max_size=N_FINGERS)


@settings(max_examples=200, deadline=None)
@given(
    steps=st.lists(st.tuples(PRESSURES, PRESSURES), min_size=1, max_size=8),
    cap_a=st.floats(1.0, 180.0),
    cap_b=st.floats(1.0, 60.0),
)
def test_no_command_above_a_cap_ever_reaches_the_driver(
    steps: list[tuple[list[float], list[float]]], cap_a: float, cap_b: float
) -> None:
    clock = VirtualClock()
    glove = RecordingGlove(SimulatedGloveConfig(), clock)
    glove.connect()
    supervisor = SafetySupervisor(glove, SafetyLimits(max_a_kpa=cap_a, max_b_kpa=cap_b), clock)
    angles = np.zeros(N_FINGERS)
    for pa, pb in steps:
        supervisor.command(np.array(pa), np.array(pb), angles)
        clock.advance(PERIOD)
    for cmd in glove.sent:
        assert np.all(cmd.pressure_a_kpa <= cap_a) and np.all(cmd.pressure_b_kpa <= cap_b)
        assert np.all(cmd.pressure_a_kpa >= 0) and np.all(cmd.pressure_b_kpa >= 0)


def test_commands_only_from_the_supervisor() -> None:
    with pytest.raises(PermissionError):
        SupervisedCommand(np.zeros(N_FINGERS), np.zeros(N_FINGERS), object())


@pytest.mark.parametrize("field", ["max_a_kpa", "max_b_kpa"])
def test_caps_above_the_paper_are_refused(field: str) -> None:
    with pytest.raises(ParameterError, match=field):
        SafetyLimits(**{field: 500.0})  # type: ignore[arg-type]


def test_link_error_type() -> None:
    assert issubclass(DeviceLinkError, ConnectionError)

"""The supervisor catches a controller going wrong: sustained oscillation above 1 Hz, and
a finger past its prescription (docs/safety.md, rows ``oscillation``, ``overshoot``)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hardware.clock import VirtualClock
from hardware.config import FaultSpec
from hardware.driver import SensorFrame, SupervisedCommand
from hardware.oscillation import OscillationDetector
from hardware.safety import Alarm, SafetyLimits, SafetySupervisor
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.trajectories import PassiveTrajectory
from tests.hardware_helpers import RecordingGlove, make_rig
from tests.test_safety import assert_latched_safe, tripped_at

PERIOD = 0.01


def _ou(rng: np.random.Generator, n: int, std: float, tau_s: float) -> np.ndarray:
    """The twin's pressure ripple: Ornstein-Uhlenbeck, ``(n, 5, 2)``."""
    a = np.exp(-PERIOD / tau_s)
    kick = std * np.sqrt(1.0 - a * a) * rng.standard_normal((n, N_FINGERS, 2))
    out = np.empty_like(kick)
    out[0] = std * rng.standard_normal((N_FINGERS, 2))
    for k in range(1, n):
        out[k] = a * out[k - 1] + kick[k]
    return np.asarray(out)


def _feed(
    seconds: float,
    seed: int,
    onset_s: float | None = None,
    angle_swing_rad: float = 0.0,
    pressure_swing_kpa: float = 0.0,
    finger: int = 2,
    phase: float = 0.0,
    ceilings: tuple[np.ndarray, np.ndarray] | None = None,
) -> SafetySupervisor:
    """Frames of a well-behaved controller on the passive protocol (1.2 rad, 25 s): the angle
    follows the setpoint with sensor noise 0.005 rad, the chambers follow their command with
    2 kPa of ripple; from ``onset_s``, one finger's angle or chamber A swings at 2 Hz.
    ``ceilings``: an active plan's chamber ceilings, handed to the supervisor each frame."""
    clock = VirtualClock()
    sup = SafetySupervisor(RecordingGlove.__new__(RecordingGlove), SafetyLimits(), clock, PERIOD)
    sup.driver = _Null()
    rng = np.random.default_rng(seed)
    n = round(seconds / PERIOD)
    t = np.arange(n, dtype=np.float64) * PERIOD
    desired = PassiveTrajectory().evaluate(t)[0]
    pressure_a = 180.0 * desired / 1.2  # smooth, as a well-behaved controller's
    ripple = _ou(rng, n, 2.0, 0.05)
    noise = 0.005 * rng.standard_normal((n, N_FINGERS))
    for k in range(n):
        angles = desired[k] + noise[k]
        pressures = np.column_stack([pressure_a[k], np.full(N_FINGERS, 5.0)]) + ripple[k]
        if onset_s is not None and t[k] >= onset_s:
            swing = np.sin(2.0 * np.pi * 2.0 * (t[k] - onset_s) + phase)
            angles[finger] += angle_swing_rad * swing
            pressures[finger, 0] += pressure_swing_kpa * swing
        clock.sleep_until(t[k])
        frame = SensorFrame(t[k], k + 1, angles, np.maximum(pressures, 0.0))
        sup.check_frame(frame, desired[k], ceilings)
        if sup.faulted:
            break
        sup.command(pressure_a[k], np.full(N_FINGERS, 5.0), angles, pressures)
    return sup


class _Null(RecordingGlove):
    """A driver that takes commands and does nothing: the frames are synthetic."""

    def __init__(self) -> None:
        self.sent = []
        self.vents = 0

    def send(self, command: SupervisedCommand) -> None:
        self.sent.append(command)

    def vent(self) -> None:
        self.vents += 1


@pytest.mark.parametrize("seed", range(3))
def test_a_well_behaved_passive_session_never_trips(seed: int) -> None:
    """Sensor noise 0.005 rad and ripple 2 kPa over four 25 s cycles: nothing."""
    sup = _feed(100.0, seed)
    assert not sup.faulted, sup.fault


@pytest.mark.parametrize(
    ("angle", "pressure", "what", "seed"),
    [(0.05, 0.0, "tracking error", s) for s in range(4)]
    + [(0.0, 20.0, "chamber A pressure", s) for s in range(4)],
)
def test_a_2_hz_oscillation_trips_within_2_s_naming_finger_frequency_amplitude(
    angle: float, pressure: float, what: str, seed: int
) -> None:
    # At several phases of the blocks, where chamber A holds enough to swing ±20 kPa.
    onset = 30.0 + 3.7 * seed
    sup = _feed(
        onset + 3.0, seed, onset, angle, pressure, finger=seed % N_FINGERS, phase=seed * 1.3
    )
    assert sup.fault is not None and sup.fault.alarm is Alarm.OSCILLATION
    assert sup.fault.timestamp_s - onset <= 2.0
    assert sup.fault.finger is not None and sup.fault.finger in sup.fault.message
    assert what in sup.fault.message
    hz = float(sup.fault.message.split(" at ")[1].split(" Hz")[0])
    assert 1.6 <= hz <= 2.4
    amplitude = float(sup.fault.message.split("±")[1].split(" ")[0])
    assert 0.5 * (angle + pressure) <= amplitude <= 1.5 * (angle + pressure)


@pytest.mark.parametrize("seed", range(4))
def test_ringing_in_an_active_grasp_trips_though_the_glove_may_not_pull_back(seed: int) -> None:
    # The grasp forbids chamber B: a finger ahead of the setpoint counts as at most
    # 0.05 rad ahead, so a ±0.05 rad ringing, the smallest the 2 Hz test trips, passes whole.
    onset = 30.0 + 3.7 * seed
    grasp = (np.full(N_FINGERS, np.inf), np.zeros(N_FINGERS))
    finger = seed % N_FINGERS
    sup = _feed(onset + 3.0, seed, onset, 0.05, finger=finger, phase=seed * 1.3, ceilings=grasp)
    assert sup.fault is not None and sup.fault.alarm is Alarm.OSCILLATION
    assert sup.fault.timestamp_s - onset <= 2.0 and sup.fault.finger == FINGERS[finger]


def test_a_finger_the_plan_vents_is_not_watched_in_error_and_is_again_once_driven() -> None:
    # No loop runs through the glove on a finger the plan vents (an active session's wait,
    # a finger yielded to the patient): its error is the patient's movement.
    vented = (np.zeros(N_FINGERS), np.zeros(N_FINGERS))
    assert not _feed(40.0, 0, 30.0, 0.2, ceilings=vented).faulted
    driven = (np.full(N_FINGERS, np.inf), np.full(N_FINGERS, np.inf))
    sup = _feed(40.0, 0, 30.0, 0.2, ceilings=driven)
    assert sup.fault is not None and sup.fault.alarm is Alarm.OSCILLATION


def test_slow_motion_tracked_late_and_a_vent_are_not_oscillation() -> None:
    """A 0.5 Hz error (partly through the filter) and single large steps do not trip."""
    det = OscillationDetector(np.array([0.03, 5.0]), PERIOD)
    t = np.arange(0.0, 30.0, PERIOD)
    slow = 0.2 * np.sin(2 * np.pi * 0.5 * t)
    steps = np.where((t % 10.0) < 5.0, 180.0, 0.0)
    assert not any(det.update(np.array([a, b])) for a, b in zip(slow, steps, strict=True))


def test_detector_costs_microseconds_per_sample_for_fifteen_channels() -> None:
    det = OscillationDetector(np.ones(3 * N_FINGERS), 0.001)
    x = np.zeros(3 * N_FINGERS)
    det.update(x)
    start = time.perf_counter()
    for _ in range(20_000):
        det.update(x)
    per_sample = (time.perf_counter() - start) / 20_000
    assert per_sample < 20e-6, per_sample  # measured about 3 µs on the 2-core VM


def test_pid_on_the_simulated_glove_never_trips_on_the_passive_protocol() -> None:
    rig = make_rig(trajectory=PassiveTrajectory(), controller="pid")
    rig.run(60.0)
    alarms = {e.alarm for e in rig.supervisor.history}
    assert not rig.supervisor.faulted and alarms <= {Alarm.ANGLE_SOFT_LIMIT}


@pytest.mark.parametrize(
    ("fault", "what"),
    [
        (FaultSpec(kind="angle_oscillation", start_s=5.0, finger=1, magnitude=0.05), "error"),
        (
            FaultSpec(kind="pressure_oscillation", start_s=5.0, finger=3, magnitude=40.0),
            "chamber A",
        ),
    ],
    ids=["angle", "pressure"],
)
def test_injected_oscillation_on_the_simulated_glove_vents_and_latches(
    fault: FaultSpec, what: str
) -> None:
    rig = make_rig([fault], trajectory=PassiveTrajectory(), controller="pid")
    rig.run(fault.start_s + 2.5)
    assert tripped_at(rig, Alarm.OSCILLATION) - fault.start_s <= 2.0
    assert rig.supervisor.fault is not None and what in rig.supervisor.fault.message
    assert rig.supervisor.fault.finger == ("index" if fault.finger == 1 else "ring")
    assert_latched_safe(rig, Alarm.OSCILLATION)


# -- overshoot ---------------------------------------------------------------------------


def test_prescription_comes_from_the_trajectory() -> None:
    rig = make_rig(trajectory=PassiveTrajectory(np.full(N_FINGERS, 0.8)))
    assert rig.supervisor._prescription is not None
    peak, rest = rig.supervisor._prescription
    np.testing.assert_array_equal(peak, 0.8)
    np.testing.assert_array_equal(rest, 0.0)


@pytest.mark.parametrize(("edge", "angle"), [("peak", 1.1), ("rest", -0.08)])
def test_past_the_prescription_holds_then_vents(edge: str, angle: float) -> None:
    """Past peak + 0.05 rad (or rest - 0.05 rad): that direction's pressure is held at
    once; still past after 0.5 s, it vents and latches, naming finger and edge."""
    clock = VirtualClock()
    driver = _Null()
    sup = SafetySupervisor(driver, SafetyLimits(), clock, PERIOD)
    sup.prescribe(np.full(N_FINGERS, 1.0), np.zeros(N_FINGERS))
    angles = np.full(N_FINGERS, 1.0 if edge == "peak" else 0.0)  # at the edge, not a jump
    pressures = np.full((N_FINGERS, 2), 30.0)
    sent: list[SupervisedCommand] = []
    for k in range(200):
        clock.sleep_until(k * PERIOD)
        if k == 50:
            angles[3] = angle
        reading = angles + 1e-3 * (k % 3)  # a live sensor, not a stuck one
        sup.check_frame(SensorFrame(k * PERIOD, k + 1, reading, pressures))
        cmd = sup.command(np.full(N_FINGERS, 40.0), np.full(N_FINGERS, 40.0), reading, pressures)
        if cmd is None:
            break
        sent.append(cmd)
    holds = [e for e in sup.history if e.alarm is Alarm.OVERSHOOT_HOLD]
    assert len(holds) == 1 and holds[0].finger == "ring" and edge in holds[0].message
    assert holds[0].timestamp_s == pytest.approx(0.5)
    col = 0 if edge == "peak" else 1
    held = [c.pressure_a_kpa[3] if col == 0 else c.pressure_b_kpa[3] for c in sent[50:]]
    assert max(held) <= 30.0  # held at what the chamber holds, not the 40 kPa asked
    assert sup.fault is not None and sup.fault.alarm is Alarm.OVERSHOOT
    assert sup.fault.finger == "ring" and edge in sup.fault.message
    assert sup.fault.timestamp_s == pytest.approx(1.0)
    assert driver.vents > 0 and len(sent) == 100  # vented at the trip, nothing sent after


def test_a_finger_pushed_below_its_rest_on_the_simulated_glove_is_held() -> None:
    """The reading shows the index finger 0.3 rad below its rest (a strong extensor spasm):
    chamber B is held at once; the controller, flexing, brings it back within 0.5 s."""
    spasm = FaultSpec(kind="noise_spike", start_s=1.0, finger=1, magnitude=-0.3)
    rig = make_rig([spasm], trajectory=PassiveTrajectory(), controller="pid")
    rig.run(2.0)
    assert tripped_at(rig, Alarm.OVERSHOOT_HOLD) == pytest.approx(1.0, abs=2 * PERIOD)
    hold = next(e for e in rig.supervisor.history if e.alarm is Alarm.OVERSHOOT_HOLD)
    assert hold.finger == "index" and "rest" in hold.message


def test_a_live_source_has_no_prescription_to_overshoot() -> None:
    sup = SafetySupervisor(_Null(), SafetyLimits(), VirtualClock(), PERIOD)
    sup.prescribe(None)
    assert sup._prescription is None
    with pytest.raises(ValueError, match="prescription"):
        sup.prescribe(np.zeros(N_FINGERS), np.ones(N_FINGERS))

"""Mirror mode in the control loop: a live source drives the setpoint, within the
affected range and rate; a silent source is held, ramped to rest, then the session
pauses, each step reported; a real LSL outlet drives a loop process on the simulated glove."""

from __future__ import annotations

import time
import uuid

import numpy as np
import pylsl  # type: ignore[import-untyped]
import pytest

from hardware.clock import VirtualClock
from hardware.config import SimulatedGloveConfig
from hardware.mirror import DropoutPolicy, LslSourceSpec, MirrorSpec, MirrorTrajectory
from hardware.process import LoopProcess, LoopSpec
from hardware.safety import Alarm, SafetyLimits
from hardware.takes import Sample
from pamcore.controllers import DEFAULT_CONTROLLER, ControllerSetup
from pamcore.mirror import MirrorMapping
from pamcore.parameters import table2_arrays
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory

FLEX, EXT = table2_arrays()
MAPPING = MirrorMapping(np.full(5, 2.0), np.full(5, 0.3), FLEX, EXT)


class ListSource:
    """A source fed by the test, as a person's hand would feed a stream."""

    def __init__(self, clock: VirtualClock) -> None:
        self.clock = clock
        self.queue: list[Sample] = []

    def push(self, angles: float) -> None:
        self.queue.append((self.clock.now(), np.full(5, angles)))

    def pull(self) -> list[Sample]:
        out, self.queue = self.queue, []
        return out

    def close(self) -> None:
        self.queue = []


def _run(
    traj: MirrorTrajectory,
    clock: VirtualClock,
    seconds: float,
    feed: float | None,
    source: ListSource,
) -> np.ndarray:
    out = []
    for _ in range(round(seconds / 0.01)):
        clock.advance(0.01)
        if feed is not None:
            source.push(feed)
        out.append(traj.evaluate(np.array([clock.now()]))[0][0])
    return np.array(out)


def test_the_setpoint_follows_the_source_within_range_and_rate() -> None:
    clock = VirtualClock()
    source = ListSource(clock)
    traj = MirrorTrajectory(source, MAPPING, clock, cutoff_hz=4.0, max_rate_rad_s=2.0)
    got = _run(traj, clock, 3.0, 5.0, source)  # a healthy hand far beyond any range
    np.testing.assert_allclose(got[-1], FLEX, atol=1e-3)  # clipped to the affected range
    assert np.all(got <= FLEX + 1e-9)
    assert np.max(np.abs(np.diff(got, axis=0))) <= 2.0 * 0.01 + 1e-9  # rate-limited
    assert traj.delay_s > 0


def test_a_silent_source_is_held_ramped_to_rest_then_the_session_pauses() -> None:
    clock = VirtualClock()
    source = ListSource(clock)
    notices: list[Alarm] = []
    paused: list[bool] = []
    traj = MirrorTrajectory(
        source,
        MAPPING,
        clock,
        notify=lambda a, m: notices.append(a),
        pause=lambda: paused.append(True),
        policy=DropoutPolicy(hold_after_s=0.25, ramp_after_s=1.0, ramp_s=2.0),
    )
    before = _run(traj, clock, 2.0, 1.0, source)[-1]
    held = _run(traj, clock, 0.9, None, source)
    assert notices == [Alarm.SOURCE_HOLD]
    np.testing.assert_allclose(held[-1], before, atol=0.02)  # held, not dropped
    ramp = _run(traj, clock, 2.5, None, source)
    assert notices == [Alarm.SOURCE_HOLD, Alarm.SOURCE_RAMP, Alarm.SOURCE_PAUSE]
    assert paused == [True]
    np.testing.assert_allclose(ramp[-1], 0.0, atol=1e-9)  # at rest
    assert np.all(np.diff(ramp, axis=0) <= 1e-9)  # monotonic back to rest, no jump
    _run(traj, clock, 0.1, 1.0, source)
    assert notices[-1] is Alarm.SOURCE_BACK


@pytest.mark.realtime
@pytest.mark.slow
def test_a_real_lsl_stream_drives_the_simulated_glove() -> None:
    name = f"pamdash-test-{uuid.uuid4().hex[:8]}"
    info = pylsl.StreamInfo(name, "FingerAngles", 5, 100.0, pylsl.cf_float32, name)
    outlet = pylsl.StreamOutlet(info)
    traj = PassiveTrajectory(peak_rad=np.full(5, 1.0), period_s=4.0)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, 0.01))
    # The product's controller: the plain PID lags a 4 s cycle by about 0.24 rad RMS, and
    # this passed with it only when the loop process started late enough to miss a cycle.
    spec = LoopSpec(
        SimulatedGloveConfig(),
        DEFAULT_CONTROLLER,
        setup,
        traj,
        SafetyLimits(),
        0.01,
        mirror=MirrorSpec(LslSourceSpec(name=name), MAPPING),
    )
    proc = LoopProcess(spec)
    proc.start()
    try:
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 6.0:
            phase = (time.perf_counter() - t0) / 4.0
            outlet.push_sample([float(1.6 * 0.5 * (1 - np.cos(2 * np.pi * phase)))] * 5)
            time.sleep(0.01)
        got = proc.samples()
    finally:
        proc.stop()
    desired = np.array([s.desired_rad for s in got])
    measured = np.array([s.measured_rad for s in got])
    assert desired[:, 1].max() > 0.6  # the stream reached the setpoint, mapped
    assert np.all(desired <= FLEX + 1e-9)
    late = slice(len(got) // 2, None)
    rmse = np.sqrt(np.mean((desired[late, 1] - measured[late, 1]) ** 2))
    assert rmse < 0.2, rmse  # the affected index finger tracks the healthy one

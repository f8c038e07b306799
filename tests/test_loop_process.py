"""The control loop in a child process: samples flow, the emergency stop works, it stops clean."""

from __future__ import annotations

import os
import signal
import time
from dataclasses import replace

import numpy as np
import pytest

from hardware.config import SerialGloveConfig, SimulatedGloveConfig
from hardware.errors import HardwareError
from hardware.loop import LoopSample
from hardware.mirror import LslSourceSpec, MirrorSpec
from hardware.process import LoopProcess, LoopSpec
from hardware.safety import Alarm, SafetyEvent, SafetyLimits
from pamcore.controllers import ControllerSetup
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory
from tests.hardware_helpers import make_rig
from tests.test_mirror_loop import MAPPING

pytestmark = pytest.mark.realtime


def _spec() -> LoopSpec:
    traj = PassiveTrajectory(period_s=10.0)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, 0.01))
    return LoopSpec(SimulatedGloveConfig(), "pid", setup, traj, SafetyLimits(), 0.01)


def _wait_for(proc: LoopProcess, alarm: Alarm, timeout_s: float = 2.0) -> float:
    start = time.perf_counter()
    while time.perf_counter() - start < timeout_s:
        if any(isinstance(e, SafetyEvent) and e.alarm is alarm for e in proc.events()):
            return time.perf_counter() - start
        time.sleep(0.002)
    raise AssertionError(f"no {alarm} within {timeout_s} s")


def test_loop_process_runs_stops_on_command_and_on_signal() -> None:
    proc = LoopProcess(_spec())
    proc.start()
    try:
        assert proc.pid is not None
        if os.geteuid() == 0:  # permitted here: the loop process is real-time
            assert os.sched_getscheduler(proc.pid) == os.SCHED_FIFO
        time.sleep(1.5)
        samples = proc.samples()
        assert len(samples) > 50
        assert all(s.safety_state == "ok" for s in samples)
        assert np.max([s.command_a_kpa.max() for s in samples]) > 10.0
        seq = [s.sequence for s in samples]
        assert seq == sorted(seq)
        proc.emergency_stop("test")
        _wait_for(proc, Alarm.EMERGENCY_STOP)
        time.sleep(0.1)
        after = proc.samples()
        assert after and after[-1].safety_state == "faulted"
        assert not after[-1].command_a_kpa.any() and not after[-1].command_b_kpa.any()
        proc.reset("test operator")
        _wait_for(proc, Alarm.RESET)
        assert proc.pid is not None
        os.kill(proc.pid, signal.SIGUSR1)  # a hardware button wired to a signal
        _wait_for(proc, Alarm.EMERGENCY_STOP)
        timing = proc.timing()
        assert timing is not None and timing.periods > 100
    finally:
        proc.stop()
    assert proc.final_timing is not None and proc.final_timing.periods > 100


def test_a_glove_that_cannot_connect_is_one_clear_error() -> None:
    spec = _spec()
    bad = LoopSpec(
        SerialGloveConfig(port="/dev/pts/9999"),
        spec.controller,
        spec.setup,
        spec.trajectory,
        spec.limits,
    )
    proc = LoopProcess(bad)
    with pytest.raises(HardwareError, match="no device at /dev/pts/9999"):
        proc.start()


def test_the_loop_ends_with_its_trajectory_and_a_pause_does_not_count() -> None:
    spec = _spec()
    timed = LoopSpec(
        spec.driver, spec.controller, spec.setup, spec.trajectory, spec.limits, 0.01, duration_s=1.0
    )
    proc = LoopProcess(timed)
    proc.start()
    try:
        proc.pause()
        time.sleep(0.5)
        assert not proc.ended
        paused = proc.samples()
        assert paused and paused[-1].command_a_kpa.max() == 0.0
        proc.resume()
        deadline = time.perf_counter() + 5.0
        while not proc.ended and time.perf_counter() < deadline:
            time.sleep(0.05)
        assert proc.ended
        assert proc.final_timing is not None
        assert proc.final_timing.periods >= 140  # ~0.5 s paused + 1 s of trajectory
    finally:
        proc.stop()


def test_a_storm_of_stop_signals_never_stalls_the_loop() -> None:
    """SIGUSR1 (the stop line's, a button's) may come at any instant of the loop's period,
    hundreds of times: each vents and latches, and the loop runs on and answers
    (docs/safety.md, "a storm of stop signals")."""
    proc = LoopProcess(_spec())
    proc.start()
    rng = np.random.default_rng(0)
    try:
        time.sleep(0.5)
        assert proc.pid is not None
        for _ in range(300):
            os.kill(proc.pid, signal.SIGUSR1)
            time.sleep(float(rng.uniform(0.0, 0.004)))
        _wait_for(proc, Alarm.EMERGENCY_STOP)
        before = proc.timing()
        time.sleep(0.5)
        after = proc.timing()
        assert before is not None and after is not None, "the loop process did not answer"
        assert after.periods - before.periods >= 40, "the loop stalled"
        latest = proc.samples()[-1]
        assert latest.safety_state == "faulted"
        assert not latest.command_a_kpa.any() and not latest.command_b_kpa.any()
    finally:
        proc.stop()


def test_a_simulated_glove_faster_than_real_time_is_the_virtual_clock_s_run_in_less_time() -> None:
    """``speed``: the loop process runs the twin on its own paced clock. Every period is
    kept and none is late, the run is the same one a virtual clock makes in this process
    (same twin, seed and controller), and it takes a tenth of the glove's time or more, at a
    low priority."""
    fast = replace(_spec(), driver=SimulatedGloveConfig(speed=10.0), duration_s=4.0)
    proc = LoopProcess(fast)
    proc.start()
    started = time.perf_counter()
    samples: list[LoopSample] = []
    try:
        # No hand waits on it: not real-time, and below everything else on the processor
        # (a real glove's loop beside it, above all).
        assert proc.pid is not None
        assert os.sched_getscheduler(proc.pid) == os.SCHED_OTHER
        assert os.getpriority(os.PRIO_PROCESS, proc.pid) >= 10
        while not proc.ended and time.perf_counter() - started < 10.0:
            samples += proc.samples()
            time.sleep(0.02)
        wall_s = time.perf_counter() - started
        samples += proc.samples()
    finally:
        proc.stop()
    # Never ahead of 10 times the wall clock; ahead of the wall clock even on a busy
    # machine, where its low priority leaves it the least of the processor.
    assert 0.4 <= wall_s < 4.0, wall_s
    assert [s.sequence for s in samples] == list(range(1, 401))  # nothing dropped
    assert proc.final_timing is not None and proc.final_timing.missed == 0
    assert proc.final_timing.max_s == 0.0  # a deadline reached is never late on this clock
    rig = make_rig()
    expected = rig.run(4.0)
    np.testing.assert_allclose(
        [s.measured_rad for s in samples], [s.measured_rad for s in expected], atol=1e-9
    )
    np.testing.assert_allclose(
        [s.command_a_kpa for s in samples], [s.command_a_kpa for s in expected], atol=1e-9
    )


def test_a_simulated_glove_faster_than_real_time_refuses_a_live_stream() -> None:
    mirror = MirrorSpec(LslSourceSpec(name="healthy-hand"), MAPPING)
    spec = replace(_spec(), driver=SimulatedGloveConfig(speed=5.0), mirror=mirror)
    with pytest.raises(HardwareError, match="faster than real time cannot follow a live stream"):
        LoopProcess(spec).start()

"""Faults on the serial line end in the safe state: the supervisor latches and vents, and the
glove itself vents (the host's best-effort VENT, else the firmware's vent-on-silence)."""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import numpy as np
import pytest

from hardware.config import FaultSpec, SerialGloveConfig, SimulatedGloveConfig
from hardware.drivers.serial_glove import SerialGlove
from hardware.drivers.simulated import SimulatedGlove
from hardware.emulator import GloveEmulator
from hardware.loop import ControlLoop
from hardware.safety import Alarm, SafetyLimits, SafetySupervisor
from pamcore.controllers import ControllerSetup, make_controller
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory

# The emulator is a process of its own whose frames must come within 30 ms: run alone.
pytestmark = [pytest.mark.realtime, pytest.mark.alone]

PERIOD = 0.01
SLACK_S = 0.05
"""Allowance for the machine's own stalls: on these VMs single 10-40 ms stalls of any
thread were measured (docs/performance.md); two real-time threads and a pty are involved."""
READ_TIMEOUT_S = SerialGloveConfig(port="-").read_timeout_s


Running = tuple[GloveEmulator, SafetySupervisor, ControlLoop]


@contextmanager
def serial_session(faults: Sequence[FaultSpec] = ()) -> Iterator[Running]:
    traj = PassiveTrajectory(period_s=10.0)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, PERIOD))
    controller = make_controller("pid", setup)
    # Compile before the emulator's clock starts, which the faults' start times count from:
    # on a cold numba cache the loop's warm-up takes seconds.
    simulated = SimulatedGlove(SimulatedGloveConfig())
    ControlLoop(simulated, controller, traj, SafetySupervisor(simulated), PERIOD).warm_up()
    emulator = GloveEmulator(rate_hz=500.0, faults=faults)
    emulator.start()
    glove = SerialGlove(SerialGloveConfig(port=emulator.device_path))
    glove.connect()
    supervisor = SafetySupervisor(glove)
    loop = ControlLoop(glove, controller, traj, supervisor, PERIOD)
    loop.start()
    try:
        yield emulator, supervisor, loop
    finally:
        loop.stop()
        glove.disconnect()
        emulator.stop()


@pytest.fixture
def running() -> Iterator[Running]:
    with serial_session() as session:
        yield session


def _until(alarm: Alarm, supervisor: SafetySupervisor, timeout_s: float) -> float:
    start = time.perf_counter()
    while time.perf_counter() - start < timeout_s:
        if supervisor.fault is not None:
            assert supervisor.fault.alarm is alarm, supervisor.fault
            return time.perf_counter() - start
        time.sleep(0.001)
    raise AssertionError(f"no {alarm} within {timeout_s} s")


@pytest.mark.parametrize(
    ("fault", "alarm", "within_s"),
    [
        (FaultSpec(kind="sensor_dropout", start_s=1.5), Alarm.SENSOR_NOT_FINITE, 3 * PERIOD),
        (FaultSpec(kind="noise_spike", start_s=1.5, magnitude=0.5), Alarm.SENSOR_JUMP, 3 * PERIOD),
        (FaultSpec(kind="stuck_sensor", start_s=1.0), Alarm.SENSOR_STUCK, 2.0),
        (FaultSpec(kind="stuck_valve", start_s=1.0), Alarm.PRESSURE_MISMATCH, 3.0),
        (FaultSpec(kind="leaking_valve", start_s=1.0, magnitude=0.6), Alarm.PRESSURE_MISMATCH, 3.0),
        (FaultSpec(kind="disconnect", start_s=1.5), Alarm.LINK_LOST, READ_TIMEOUT_S + 3 * PERIOD),
        (FaultSpec(kind="angle_oscillation", start_s=1.0, magnitude=0.05), Alarm.OSCILLATION, 2.0),
        (
            FaultSpec(kind="pressure_oscillation", start_s=1.0, magnitude=40.0),
            Alarm.OSCILLATION,
            2.0,
        ),
    ],
    ids=lambda v: getattr(v, "kind", getattr(v, "value", str(v))),
)
def test_alarm_table_faults_through_the_serial_emulator(
    fault: FaultSpec, alarm: Alarm, within_s: float
) -> None:
    with serial_session([fault]) as (emulator, supervisor, _):
        _until(alarm, supervisor, fault.start_s + within_s + 2.0)
        assert supervisor.fault is not None
        # Both clocks are time.perf_counter: measure from the fault's own start.
        elapsed = supervisor.fault.timestamp_s - (emulator.started_at_s + fault.start_s)
        assert 0.0 <= elapsed <= within_s + 3 * PERIOD + SLACK_S
        time.sleep(0.2)  # the host's VENT, or the firmware's vent-on-silence
        assert np.all(emulator.applied_pressures_kpa == 0.0)
        assert supervisor.faulted


def test_a_dead_line_is_named_before_the_watchdog_calls_the_loop_stalled() -> None:
    """A read that waits for a silent glove stalls the loop: the driver must give up (and
    say ``link_lost``) at least a period before the watchdog's stall window ends."""
    assert SafetyLimits().stall_periods * PERIOD > READ_TIMEOUT_S + PERIOD


@pytest.mark.parametrize("fault", ["crc", "framing", "dead line"])
def test_serial_link_fault_latches_and_vents(
    running: tuple[GloveEmulator, SafetySupervisor, ControlLoop], fault: str
) -> None:
    emulator, supervisor, _ = running
    time.sleep(1.0)
    assert not supervisor.faulted
    assert np.max(emulator.applied_pressures_kpa) > 5.0  # it is pressurised
    if fault == "dead line":
        emulator.set_muted(True)
        elapsed = _until(Alarm.LINK_LOST, supervisor, 1.0)
        # the driver's read timeout, and a period
        assert elapsed <= READ_TIMEOUT_S + 3 * PERIOD + SLACK_S
    else:
        emulator.inject_corruption(fault)  # type: ignore[arg-type]
        elapsed = _until(Alarm.LINK_LOST, supervisor, 1.0)
        assert elapsed <= 3 * PERIOD + SLACK_S
    time.sleep(0.2)  # the host's VENT, or the firmware's 100 ms vent-on-silence
    assert np.all(emulator.applied_pressures_kpa == 0.0)
    time.sleep(0.3)
    assert supervisor.faulted  # latched: nothing restarts by itself

"""The NI-DAQmx glove driver (``hardware/drivers/nidaq.py``), against a FAKE of NI's hardware.

No NI device, and no NI-DAQmx driver runtime, can exist on the CI machine: the real
``nidaqmx`` package there fails at the first ``nidaqmx.Task()`` with
``DaqNotFoundError`` ("Could not find an installation of NI-DAQmx"). So the tests
below inject a small fake ``nidaqmx`` module into ``sys.modules`` (``FakeNi``): it
records the channels each task creates, returns the input voltages a test sets,
records every output write, and raises NI-shaped errors on demand. It copies the
few behaviours of real DAQmx the driver relies on: the error classes and their
``error_code``, refusing an output outside a channel's ``[min_val, max_val]``
(error -200561), and a task that may be closed only once.

The fake is the one stand-in in these tests: configurations, scaling, the driver
and the example TOML file are all the real thing.
"""

from __future__ import annotations

import enum
import math
import sys
import time
import tomllib
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.config import NiDaqChannel, NiDaqGloveConfig, load_driver_config, make_driver
from hardware.driver import SupervisedCommand
from hardware.drivers.nidaq import NiDaqGlove, load_nidaq_config
from hardware.errors import DeviceLinkError, DeviceNotConnectedError, DriverConfigError
from pamcore.parameters import FINGERS, N_FINGERS
from tests.hardware_helpers import supervised_command

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "nidaq-usb62xx.toml"

# -- the fake of NI hardware -----------------------------------------------------------------


class FakeError(Exception):
    """``nidaqmx.errors.Error``: the base of every nidaqmx error."""


class FakeDaqNotFoundError(FakeError):
    """``nidaqmx.errors.DaqNotFoundError``: the NI-DAQmx runtime is not installed."""


class FakeDaqNotSupportedError(FakeError):
    """``nidaqmx.errors.DaqNotSupportedError``: NI-DAQmx does not run on this OS."""


class FakeDaqError(FakeError):
    """``nidaqmx.errors.DaqError``: an NI-DAQmx call failed with ``error_code``."""

    def __init__(self, message: str, error_code: int) -> None:
        super().__init__(f"{message}\n\nStatus Code: {error_code}")
        self.error_code = error_code


class FakeDaqReadError(FakeDaqError):
    """``nidaqmx.errors.DaqReadError``."""


class FakeTerminalConfiguration(enum.Enum):
    """``nidaqmx.constants.TerminalConfiguration``, with NI's values."""

    RSE = 10083
    NRSE = 10078
    DIFF = 10106
    PSEUDO_DIFF = 12529
    DEFAULT = -1


@dataclass
class FakeChannel:
    physical: str
    name: str
    min_val: float
    max_val: float
    terminal_config: FakeTerminalConfiguration | None = None


class FakeChannels:
    """``task.ai_channels`` / ``task.ao_channels``."""

    def __init__(self, task: FakeTask) -> None:
        self._task = task

    def add_ai_voltage_chan(
        self,
        physical_channel: str,
        name_to_assign_to_channel: str = "",
        terminal_config: FakeTerminalConfiguration = FakeTerminalConfiguration.DEFAULT,
        min_val: float = -5.0,
        max_val: float = 5.0,
    ) -> None:
        self._task.add("ai", physical_channel, name_to_assign_to_channel, min_val, max_val)
        self._task.channels[-1].terminal_config = terminal_config

    def add_ao_voltage_chan(
        self,
        physical_channel: str,
        name_to_assign_to_channel: str = "",
        min_val: float = -10.0,
        max_val: float = 10.0,
    ) -> None:
        self._task.add("ao", physical_channel, name_to_assign_to_channel, min_val, max_val)


class FakeTask:
    """``nidaqmx.Task`` for on-demand (software-timed) analog input or output."""

    def __init__(self, ni: FakeNi) -> None:
        if ni.runtime_error is not None:
            raise ni.runtime_error
        self.ni = ni
        self.kind = ""
        self.channels: list[FakeChannel] = []
        self.ai_channels = FakeChannels(self)
        self.ao_channels = FakeChannels(self)
        self.started = False
        self.closes = 0
        self.writes: list[list[float]] = []
        ni.tasks.append(self)

    def add(self, kind: str, physical: str, name: str, min_val: float, max_val: float) -> None:
        assert self.kind in ("", kind), "one task holds one kind of channel"
        if physical in self.ni.channel_errors:
            raise FakeDaqError("Device identifier is invalid.", self.ni.channel_errors[physical])
        self.kind = kind
        self.channels.append(FakeChannel(physical, name, min_val, max_val))

    def start(self) -> None:
        self._check_open()
        if self.ni.start_error is not None:
            raise FakeDaqError("The specified resource is reserved.", self.ni.start_error)
        self.started = True

    def read(self, timeout: float = 10.0) -> list[float]:
        self._check_open()
        assert self.kind == "ai" and timeout <= 1.0
        if self.ni.read_error:
            raise FakeDaqReadError("Device cannot be accessed.", -201003)
        return list(self.ni.input_volts)

    def write(self, data: list[float], timeout: float = 10.0) -> int:
        self._check_open()
        assert self.kind == "ao" and timeout <= 1.0
        assert len(data) == len(self.channels)
        if self.ni.write_error:
            raise FakeDaqError("Device cannot be accessed.", -201003)
        for value, channel in zip(data, self.channels, strict=True):
            if not channel.min_val <= value <= channel.max_val:
                raise FakeDaqError("Attempted writing analog data that is too large.", -200561)
        self.writes.append([float(v) for v in data])
        return 1

    def close(self) -> None:
        # Real nidaqmx warns (DaqResourceWarning) on a second close; fail louder here.
        assert self.closes == 0, "task closed twice"
        self.closes += 1

    def _check_open(self) -> None:
        assert self.closes == 0, "task used after close()"


@dataclass
class FakeNi:
    """The fake NI system: every task made, and the faults a test asks for."""

    tasks: list[FakeTask] = field(default_factory=list)
    input_volts: list[float] = field(default_factory=lambda: [0.0] * 15)
    runtime_error: Exception | None = None
    channel_errors: dict[str, int] = field(default_factory=dict)
    start_error: int | None = None
    read_error: bool = False
    write_error: bool = False

    def task(self, kind: str) -> FakeTask:
        (task,) = [t for t in self.tasks if t.kind == kind]
        return task

    def modules(self) -> dict[str, types.ModuleType]:
        root = types.ModuleType("nidaqmx", "FAKE of NI's nidaqmx, for tests only")
        errors = types.ModuleType("nidaqmx.errors")
        constants = types.ModuleType("nidaqmx.constants")
        errors.__dict__.update(
            Error=FakeError,
            DaqNotFoundError=FakeDaqNotFoundError,
            DaqNotSupportedError=FakeDaqNotSupportedError,
            DaqError=FakeDaqError,
            DaqReadError=FakeDaqReadError,
        )
        constants.__dict__.update(TerminalConfiguration=FakeTerminalConfiguration)
        root.__dict__.update(Task=lambda: FakeTask(self), errors=errors, constants=constants)
        return {"nidaqmx": root, "nidaqmx.errors": errors, "nidaqmx.constants": constants}


@pytest.fixture
def ni(monkeypatch: pytest.MonkeyPatch) -> FakeNi:
    """The fake NI system, installed as ``nidaqmx`` for this test only."""
    fake = FakeNi()
    for name, module in fake.modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    return fake


# -- configurations and commands -------------------------------------------------------------

MAX_V = 9.0


def distinct_config() -> NiDaqGloveConfig:
    """Every channel scaled differently, so a swapped channel shows in the numbers."""
    return NiDaqGloveConfig(
        flex=[
            NiDaqChannel(channel=f"Dev1/ai{i}", gain=1.0 + 0.1 * i, offset=-0.5) for i in range(5)
        ],
        pressure=[
            NiDaqChannel(channel=f"Dev1/ai{5 + i}", gain=50.0 + i, offset=-10.0 - i)
            for i in range(10)
        ],
        valves=[
            # Valve 1 (thumb B) has a negative offset: 0 kPa asks for -0.5 V, which clips to 0.
            NiDaqChannel(channel=f"cDAQ1Mod1/ao{i}", gain=0.05, offset=-0.5 if i == 1 else 0.01 * i)
            for i in range(10)
        ],
        max_output_v=MAX_V,
    )


def command(a_kpa: list[float], b_kpa: list[float]) -> SupervisedCommand:
    # From a supervisor, the only maker of commands: above its caps (180 and 60 kPa) the
    # driver gets them capped, as it would in a session.
    return supervised_command(np.array(a_kpa), np.array(b_kpa))


def one_line(message: str) -> bool:
    return "\n" not in message and message.strip() == message and len(message) < 300


# -- (a) without nidaqmx ----------------------------------------------------------------------


def test_without_the_package_connect_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    # None in sys.modules makes "import nidaqmx" fail whether or not it is installed.
    monkeypatch.setitem(sys.modules, "nidaqmx", None)
    glove = make_driver(distinct_config())  # the factory itself never imports nidaqmx
    assert isinstance(glove, NiDaqGlove)
    with pytest.raises(DriverConfigError) as info:
        glove.connect()
    message = str(info.value)
    assert "pip install '.[nidaq]'" in message
    assert "NI-DAQmx driver runtime" in message
    assert one_line(message)
    assert not glove.is_connected
    glove.disconnect()  # nothing open: a no-op


def test_without_the_ni_runtime_connect_says_so(ni: FakeNi) -> None:
    # The real package's own message on a machine without NI-DAQmx.
    ni.runtime_error = FakeDaqNotFoundError(
        "Could not find an installation of NI-DAQmx. Please ensure that NI-DAQmx is "
        "installed on this machine or contact National Instruments for support."
    )
    with pytest.raises(DriverConfigError) as info:
        NiDaqGlove(distinct_config()).connect()
    message = str(info.value)
    assert "NI-DAQmx driver runtime is not installed" in message
    assert "ni.com" in message
    assert one_line(message)


def test_an_absent_device_is_named_and_nothing_stays_open(ni: FakeNi) -> None:
    ni.channel_errors["Dev1/ai3"] = -200220  # INVALID_DEVICE_ID
    glove = NiDaqGlove(distinct_config())
    with pytest.raises(DriverConfigError) as info:
        glove.connect()
    message = str(info.value)
    assert "'Dev1'" in message and "'Dev1/ai3'" in message and "NI MAX" in message
    assert one_line(message)
    assert not glove.is_connected
    assert ni.tasks and all(t.closes == 1 for t in ni.tasks)
    assert ni.task("ao").writes == [[0.0] * 10]  # the valves were vented before the failure


def test_an_output_channel_on_a_usb_6210_is_explained(ni: FakeNi) -> None:
    config = distinct_config().model_copy(
        update={"valves": [NiDaqChannel(channel=f"Dev1/ao{i}", gain=0.05) for i in range(10)]}
    )
    ni.channel_errors["Dev1/ao0"] = -200170  # PHYSICAL_CHAN_DOES_NOT_EXIST
    with pytest.raises(DriverConfigError) as info:
        NiDaqGlove(config).connect()
    assert "a USB-6210 has no analog outputs" in str(info.value)
    assert one_line(str(info.value))


def test_a_busy_device_is_a_link_error(ni: FakeNi) -> None:
    ni.start_error = -50103  # PAL_RESOURCE_RESERVED: another program holds the device
    with pytest.raises(DeviceLinkError) as info:
        NiDaqGlove(distinct_config()).connect()
    assert "-50103" in str(info.value) and one_line(str(info.value))
    assert all(t.closes == 1 for t in ni.tasks)


# -- (b) against the fake ---------------------------------------------------------------------


def test_connect_creates_the_channels_in_order_and_vents_first(ni: FakeNi) -> None:
    config = distinct_config()
    glove = NiDaqGlove(config)
    glove.connect()
    assert glove.is_connected
    ao, ai = ni.tasks  # outputs first, so the valves vent before anything else
    assert ao.kind == "ao" and ai.kind == "ai" and ao.started and ai.started

    assert [c.physical for c in ao.channels] == [c.channel for c in config.valves]
    assert [c.name for c in ao.channels] == [f"valve_{f}_{c}" for f in FINGERS for c in "ab"]
    assert all((c.min_val, c.max_val) == (0.0, MAX_V) for c in ao.channels)
    assert ao.writes == [[0.0] * 10]

    assert [c.physical for c in ai.channels] == [
        c.channel for c in (*config.flex, *config.pressure)
    ]
    assert [c.name for c in ai.channels] == [f"flex_{f}" for f in FINGERS] + [
        f"pressure_{f}_{c}" for f in FINGERS for c in "ab"
    ]
    assert all(c.terminal_config is FakeTerminalConfiguration.RSE for c in ai.channels)
    assert all((c.min_val, c.max_val) == (-10.0, 10.0) for c in ai.channels)
    glove.disconnect()


def test_read_frame_scales_volts_to_rad_and_kpa(ni: FakeNi) -> None:
    config = distinct_config()
    volts = [0.1 * i + 0.25 for i in range(15)]
    ni.input_volts = volts
    with NiDaqGlove(config) as glove:
        before = time.perf_counter()
        first = glove.read_frame()
        second = glove.read_frame()
        after = time.perf_counter()

    expected_rad = [c.offset + c.gain * v for c, v in zip(config.flex, volts[:5], strict=True)]
    expected_kpa = [c.offset + c.gain * v for c, v in zip(config.pressure, volts[5:], strict=True)]
    np.testing.assert_allclose(first.angles_rad, expected_rad)
    assert first.pressures_kpa.shape == (N_FINGERS, 2)
    np.testing.assert_allclose(first.pressures_kpa.reshape(-1), expected_kpa)
    # [A, B] per finger: row 1 is the index finger, from Dev1/ai7 (A) and Dev1/ai8 (B).
    np.testing.assert_allclose(first.pressures_kpa[1], [expected_kpa[2], expected_kpa[3]])
    assert first.healthy and second.healthy
    assert (first.sequence, second.sequence) == (1, 2)
    assert before <= first.timestamp_s <= second.timestamp_s <= after  # time.perf_counter


def test_send_scales_kpa_to_volts_and_clips(ni: FakeNi) -> None:
    config = distinct_config()
    a = [0.0, 40.0, 100.0, 170.0, 500.0]  # 500 kPa: capped at 180 kPa, still above 9 V
    b = [0.0, 10.0, 20.0, 30.0, 60.0]
    sent = command(a, b)
    with NiDaqGlove(config) as glove:
        glove.send(sent)
        written = ni.task("ao").writes[-1]

    assert sent.pressure_a_kpa[4] == 180.0
    kpa = [p for pair in zip(sent.pressure_a_kpa, b, strict=True) for p in pair]  # A, B
    raw = [c.offset + c.gain * p for c, p in zip(config.valves, kpa, strict=True)]
    np.testing.assert_allclose(written, np.clip(raw, 0.0, MAX_V))
    assert written[1] == 0.0  # thumb B: 0 kPa with a -0.5 V offset clips at 0 V, not below
    assert written[8] == MAX_V  # little A: 180 kPa, 9.08 V, clips at the ceiling
    assert written[2] == pytest.approx(0.02 + 0.05 * 40.0)  # index A


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 1e4), min_size=10, max_size=10))
def test_no_command_leaves_zero_to_max_output_v(pressures: list[float]) -> None:
    glove = NiDaqGlove(distinct_config())
    volts = glove.output_volts(command(pressures[:5], pressures[5:]))
    assert volts.shape == (10,)
    assert np.all(volts >= 0.0) and np.all(volts <= MAX_V)


def test_vent_writes_zero_volts_everywhere(ni: FakeNi) -> None:
    with NiDaqGlove(distinct_config()) as glove:
        glove.send(command([100.0] * 5, [30.0] * 5))
        glove.vent()
        writes = list(ni.task("ao").writes)
    zeros = [0.0] * 10
    # connect vents, send, vent; (the context's disconnect vents once more, after this)
    assert len(writes) == 3 and writes[0] == writes[2] == zeros and writes[1] != zeros
    assert ni.task("ao").writes[-1] == zeros


def test_a_failed_vent_does_not_raise_and_marks_the_link_lost(ni: FakeNi) -> None:
    glove = NiDaqGlove(distinct_config())
    glove.connect()
    ni.write_error = True
    glove.vent()  # must not raise
    assert not glove.is_connected
    with pytest.raises(DeviceLinkError):
        glove.read_frame()
    glove.disconnect()
    assert all(t.closes == 1 for t in ni.tasks)


def test_a_daq_error_on_read_is_a_link_error(ni: FakeNi) -> None:
    with NiDaqGlove(distinct_config()) as glove:
        ni.read_error = True
        with pytest.raises(DeviceLinkError) as info:
            glove.read_frame()
        assert "-201003" in str(info.value) and one_line(str(info.value))


def test_a_daq_error_on_send_is_a_link_error(ni: FakeNi) -> None:
    with NiDaqGlove(distinct_config()) as glove:
        ni.write_error = True
        with pytest.raises(DeviceLinkError):
            glove.send(command([10.0] * 5, [0.0] * 5))


def test_disconnect_vents_closes_both_tasks_and_is_idempotent(ni: FakeNi) -> None:
    glove = NiDaqGlove(distinct_config())
    glove.connect()
    glove.send(command([50.0] * 5, [0.0] * 5))
    glove.disconnect()
    glove.disconnect()
    ao, ai = ni.tasks
    assert ao.writes[-1] == [0.0] * 10
    assert ao.closes == 1 and ai.closes == 1
    assert not glove.is_connected
    with pytest.raises(DeviceNotConnectedError):
        glove.read_frame()
    with pytest.raises(DeviceNotConnectedError):
        glove.send(command([0.0] * 5, [0.0] * 5))
    glove.vent()  # no tasks: nothing to write, and no error

    glove.connect()  # a fresh pair of tasks, counting frames from 1 again
    assert len(ni.tasks) == 4 and glove.read_frame().sequence == 1
    glove.disconnect()


# -- (c) the example configuration ------------------------------------------------------------


def test_the_example_toml_validates_and_names_its_devices() -> None:
    config = load_driver_config(tomllib.loads(EXAMPLE.read_text(encoding="utf-8")))
    assert isinstance(config, NiDaqGloveConfig)
    assert config == load_nidaq_config(EXAMPLE)
    inputs = [c.channel for c in (*config.flex, *config.pressure)]
    assert inputs == [f"Dev1/ai{i}" for i in range(15)]  # the USB-6210
    assert [c.channel for c in config.valves] == [f"cDAQ1Mod1/ao{i}" for i in range(10)]  # NI 9264
    # The ceiling is the paper's 180 kPa in chamber A with the example's valve scaling.
    assert config.valves[0].offset + config.valves[0].gain * 180.0 == pytest.approx(
        config.max_output_v
    )
    # A straight finger at 1.20 V reads 0 rad; a 90-degree bend at 2.40 V reads pi/2.
    thumb = config.flex[0]
    assert thumb.offset + thumb.gain * 1.20 == pytest.approx(0.0, abs=1e-3)
    assert thumb.offset + thumb.gain * 2.40 == pytest.approx(math.pi / 2, abs=1e-3)


def test_the_example_runs_on_the_fake(ni: FakeNi) -> None:
    ni.input_volts = [1.20] * 5 + [0.5] * 10  # straight fingers, 0 kPa
    with NiDaqGlove(load_nidaq_config(EXAMPLE)) as glove:
        frame = glove.read_frame()
    np.testing.assert_allclose(frame.angles_rad, 0.0, atol=1e-3)
    np.testing.assert_allclose(frame.pressures_kpa, 0.0, atol=1e-9)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (None, "cannot read"),
        ("flex = [", "not valid TOML"),
        ('type = "serial"\nport = "/dev/ttyACM0"\n', "needs 'nidaq'"),
        ("max_output_v = 5.0\n", "driver nidaq: flex"),
    ],
)
def test_load_nidaq_config_errors_are_one_line(
    tmp_path: Path, text: str | None, expected: str
) -> None:
    path = tmp_path / "rig.toml"
    if text is not None:
        path.write_text(text, encoding="utf-8")
    with pytest.raises(DriverConfigError) as info:
        load_nidaq_config(path)
    assert expected in str(info.value)
    assert one_line(str(info.value))


def test_fake_is_only_installed_per_test() -> None:
    module: Any = sys.modules.get("nidaqmx")
    assert module is None or "FAKE" not in (module.__doc__ or "")

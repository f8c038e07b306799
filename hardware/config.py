"""Driver configurations, chosen by their ``type``, and the factory that builds drivers.

As LeRobot registers robot configs by type name and imports implementations
lazily, so that a vendor package (``nidaqmx``) is needed only when its driver
is chosen.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from hardware.calibration import FlexCalibration
from hardware.clock import Clock, MonotonicClock, PacedClock
from hardware.errors import DriverConfigError
from pamcore.patient import (
    FATIGUE_TIME_CONSTANT_S,
    MAX_CAPACITY_N_M,
    RECOVERY_TIME_CONSTANT_S,
    PatientParameters,
)

if TYPE_CHECKING:
    from hardware.driver import GloveDriver

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

FaultKind = Literal[
    "sensor_dropout",
    "stuck_sensor",
    "noise_spike",
    "stuck_valve",
    "leaking_valve",
    "disconnect",
    "angle_oscillation",
    "pressure_oscillation",
]


class FaultSpec(BaseModel):
    """A fault the simulated glove injects.

    * ``sensor_dropout``: the finger's angle reads NaN.
    * ``stuck_sensor``: the finger's angle freezes at its value when the fault starts.
    * ``noise_spike``: ``magnitude`` rad is added to the finger's angle.
    * ``stuck_valve``: the finger's chamber-A valve stays at the pressure it had.
    * ``leaking_valve``: the finger's chamber A loses ``magnitude`` (0-1) of its pressure.
    * ``disconnect``: the glove stops answering (every read fails).
    * ``angle_oscillation``: ``magnitude`` rad at ``frequency_hz`` is added to the finger's
      angle reading (a tremor, or what a ringing controller would show).
    * ``pressure_oscillation``: the finger's chamber-A valve swings ``magnitude`` kPa about
      its command at ``frequency_hz`` (a hunting regulator, a ringing controller).
    """

    model_config = _STRICT

    kind: FaultKind
    start_s: Annotated[float, Field(ge=0.0)]
    duration_s: Annotated[float, Field(gt=0.0)] | None = None
    finger: Annotated[int, Field(ge=0, le=4)] = 1
    magnitude: float = 0.5
    frequency_hz: Annotated[float, Field(gt=0.0, le=100.0)] = 2.0

    def active(self, t_s: float) -> bool:
        end = float("inf") if self.duration_s is None else self.start_s + self.duration_s
        return self.start_s <= t_s < end


Capacity = Annotated[float, Field(ge=0.0, le=MAX_CAPACITY_N_M)]
Capacities = Capacity | Annotated[list[Capacity], Field(min_length=5, max_length=5)]


class SimulatedPatientConfig(BaseModel):
    """The simulated patient's voluntary side (``pamcore.patient``): capacities per finger
    (thumb to little) or one for all, N·m, and the fatigue time constants, s."""

    model_config = _STRICT

    flexion_capacity_n_m: Capacities = 0.0
    extension_capacity_n_m: Capacities = 0.0
    fatigue_time_constant_s: Annotated[float, Field(ge=1.0, le=1e5)] = FATIGUE_TIME_CONSTANT_S
    recovery_time_constant_s: Annotated[float, Field(ge=1.0, le=1e5)] = RECOVERY_TIME_CONSTANT_S

    def parameters(self) -> PatientParameters:
        return PatientParameters(
            np.asarray(self.flexion_capacity_n_m, dtype=np.float64),
            np.asarray(self.extension_capacity_n_m, dtype=np.float64),
            self.fatigue_time_constant_s,
            self.recovery_time_constant_s,
        )


MAX_SPEED = 20.0
"""The fastest a simulated glove may run, in multiples of real time: the server recorded every
sample of an identification session at 100 Hz so (``tests/test_identification_session.py``)."""


class SimulatedGloveConfig(BaseModel):
    """The digital twin behind the driver interface."""

    model_config = _STRICT

    type: Literal["simulated"] = "simulated"
    plant: Path | None = None
    """Plant TOML file; the calibrated paper twin when absent."""
    seed: int = 0
    faults: list[FaultSpec] = Field(default_factory=list)
    patient: SimulatedPatientConfig | None = None
    """The patient's voluntary torque and fatigue; none (a paralysed hand) when absent.
    The patient does what the glove's driver is told to instruct (``GloveDriver.instruct``)."""
    speed: Annotated[float, Field(ge=1.0, le=MAX_SPEED)] = 1.0
    """How many times faster than the wall clock the twin's time runs: 1 (real time) for a
    demonstration or a bedside rehearsal; above 1 the twin runs on its own clock
    (:class:`~hardware.clock.PacedClock`), for research sessions (an identification's
    4½-minute protocol in seconds) and tests. Sessions that follow a live stream (a mirror
    source, EMG) need 1."""


class SerialGloveConfig(BaseModel):
    """A microcontroller glove on a serial line (``docs/serial-protocol.md``)."""

    model_config = _STRICT

    type: Literal["serial"] = "serial"
    port: str
    baudrate: Annotated[int, Field(ge=9600, le=12_000_000)] = 1_000_000
    read_timeout_s: Annotated[float, Field(gt=0.0, le=1.0)] = 0.03
    """How long a read waits for a FRAME before the line counts as dead. Shorter than the
    safety watchdog's stall window (5 periods of 10 ms) less one period, so a silent glove is
    reported as ``link_lost`` by the driver, not as a stalled loop by the watchdog."""
    calibration: FlexCalibration = Field(default_factory=FlexCalibration.linear)


class NiDaqChannel(BaseModel):
    """One analog channel and its linear scaling: value = offset + gain · volts."""

    model_config = _STRICT

    channel: str
    gain: float
    offset: float = 0.0


class NiDaqGloveConfig(BaseModel):
    """The paper's rig: an NI USB-62xx through ``nidaqmx`` (``pip install '.[nidaq]'``)."""

    model_config = _STRICT

    type: Literal["nidaq"] = "nidaq"
    flex: Annotated[list[NiDaqChannel], Field(min_length=5, max_length=5)]
    """Analog inputs of the flex sensors, thumb to little; scaled to rad."""
    pressure: Annotated[list[NiDaqChannel], Field(min_length=10, max_length=10)]
    """Analog inputs of the pressure transducers, A then B per finger; scaled to kPa."""
    valves: Annotated[list[NiDaqChannel], Field(min_length=10, max_length=10)]
    """Analog outputs to the proportional valves, A then B per finger; gain in V per kPa."""
    max_output_v: Annotated[float, Field(gt=0.0, le=10.0)] = 10.0


DriverConfig = Annotated[
    SimulatedGloveConfig | SerialGloveConfig | NiDaqGloveConfig, Field(discriminator="type")
]
DRIVER_TYPES = ("simulated", "serial", "nidaq")


def load_driver_config(
    data: dict[str, Any],
) -> SimulatedGloveConfig | SerialGloveConfig | NiDaqGloveConfig:
    """Validate a driver configuration; one-line :class:`DriverConfigError` otherwise."""
    kind = data.get("type")
    if kind not in DRIVER_TYPES:
        raise DriverConfigError(f"unknown driver {kind!r}; allowed: {', '.join(DRIVER_TYPES)}")
    try:
        config: SimulatedGloveConfig | SerialGloveConfig | NiDaqGloveConfig = TypeAdapter(
            DriverConfig
        ).validate_python(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"][1:])
        raise DriverConfigError(f"driver {kind}: {loc}: {err['msg']}") from None
    return config


def in_real_time(config: SimulatedGloveConfig | SerialGloveConfig | NiDaqGloveConfig) -> bool:
    """Whether a session on this glove runs against the wall clock: every glove but a
    simulated one sped up (``SimulatedGloveConfig.speed``)."""
    return not (isinstance(config, SimulatedGloveConfig) and config.speed > 1.0)


def loop_clock(config: SimulatedGloveConfig | SerialGloveConfig | NiDaqGloveConfig) -> Clock:
    """The clock a session on this glove runs on: the wall clock, or a sped-up simulated
    glove's own."""
    if isinstance(config, SimulatedGloveConfig) and not in_real_time(config):
        return PacedClock(config.speed)
    return MonotonicClock()


def make_driver(
    config: SimulatedGloveConfig | SerialGloveConfig | NiDaqGloveConfig, clock: Clock | None = None
) -> GloveDriver:
    """Build the driver a configuration names, importing only that driver's module."""
    if isinstance(config, SimulatedGloveConfig):
        from hardware.drivers.simulated import SimulatedGlove  # noqa: PLC0415

        return SimulatedGlove(config, clock)
    if isinstance(config, SerialGloveConfig):
        from hardware.drivers.serial_glove import SerialGlove  # noqa: PLC0415

        return SerialGlove(config)
    from hardware.drivers.nidaq import NiDaqGlove  # noqa: PLC0415

    return NiDaqGlove(config)

"""One interface for every five-finger glove, after LeRobot's ``Robot`` base class.

A driver reads sensor frames (timestamp, five bending angles, ten chamber
pressures, a health flag), takes pressure commands, vents, and closes.
Nothing above this layer knows which driver it talks to.

Pressure commands reach a driver only as a :class:`SupervisedCommand`, which
only the safety supervisor (:mod:`hardware.safety`) makes: a controller's
output cannot be sent to a valve without passing its checks. Venting needs no
permission: it is the safe state.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from types import TracebackType

import numpy as np

from hardware.errors import DeviceNotConnectedError
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS


@dataclass(frozen=True)
class SensorFrame:
    """One reading of the glove.

    Attributes:
        timestamp_s: when the device sampled it, on the driver's monotonic clock, s.
        sequence: the device's frame counter (increases by one per frame).
        angles_rad: bending angle per finger, ``(5,)``, rad (positive flexes).
        pressures_kpa: measured chamber pressures, ``(5, 2)`` (A, B), kPa gauge.
        healthy: the device's own health flag (false: it reports a fault).
    """

    timestamp_s: float
    sequence: int
    angles_rad: FloatArray
    pressures_kpa: FloatArray
    healthy: bool = True


_SUPERVISOR_KEY = object()


@dataclass(frozen=True)
class SupervisedCommand:
    """Chamber pressures, ``(5,)`` each, kPa, that the safety supervisor has checked.

    Built only by :meth:`SupervisedCommand.issue`, which the supervisor calls.
    """

    pressure_a_kpa: FloatArray
    pressure_b_kpa: FloatArray
    key: object

    def __post_init__(self) -> None:
        if self.key is not _SUPERVISOR_KEY:
            raise PermissionError("pressure commands come only from the safety supervisor")
        for name in ("pressure_a_kpa", "pressure_b_kpa"):
            arr = np.array(getattr(self, name), dtype=np.float64)  # a copy, then frozen
            # min >= 0 and max < inf: no NaN (it fails both), no infinity, nothing negative.
            if arr.shape != (N_FINGERS,) or not (arr.min() >= 0.0 and arr.max() < np.inf):
                raise ValueError(f"{name} must be {N_FINGERS} finite pressures >= 0 kPa")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def issue(cls, pressure_a_kpa: FloatArray, pressure_b_kpa: FloatArray) -> SupervisedCommand:
        """For :class:`~hardware.safety.SafetySupervisor` only."""
        return cls(pressure_a_kpa, pressure_b_kpa, _SUPERVISOR_KEY)


class GloveDriver(ABC):
    """A five-finger glove. Use as a context manager, or ``connect()``/``disconnect()``."""

    name: str = "glove"

    @property
    @abstractmethod
    def is_connected(self) -> bool:
        """Whether the glove is connected and usable."""

    @abstractmethod
    def connect(self) -> None:
        """Open the link; the chambers start vented.

        Raises:
            DriverConfigError: the configuration names something missing.
            DeviceLinkError: the device does not answer.
        """

    @abstractmethod
    def read_frame(self) -> SensorFrame:
        """The newest sensor frame.

        Raises:
            DeviceNotConnectedError: before ``connect()``.
            DeviceLinkError: the link is lost or corrupted.
        """

    @abstractmethod
    def send(self, command: SupervisedCommand) -> None:
        """Set the ten chamber pressures."""

    @abstractmethod
    def vent(self) -> None:
        """Vent every chamber now. Must not raise on a connected driver."""

    def instruct(self, intent: FloatArray) -> None:
        """What the patient is asked to do now, per finger ``(5,)`` in [-1, 1]: positive
        "flex as far as you can", negative "extend", 0 "relax" (an assessment's instruction).

        A glove cannot tell its wearer anything (the console shows the instruction), so a
        real glove ignores it; the simulated glove's patient obeys it.
        """
        del intent  # nobody to tell

    @abstractmethod
    def disconnect(self) -> None:
        """Vent, then close the link. Safe to call twice."""

    def _require_connected(self) -> None:
        if not self.is_connected:
            raise DeviceNotConnectedError(f"{self.name} is not connected; call connect() first")

    def __enter__(self) -> GloveDriver:
        self.connect()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.disconnect()

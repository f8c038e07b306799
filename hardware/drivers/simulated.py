"""The simulated glove: the pamcore digital twin behind the driver interface.

In real time (:class:`~hardware.clock.MonotonicClock`) for the server, or on a
:class:`~hardware.clock.VirtualClock` for tests, where a control loop runs as
fast as the CPU goes. The twin advances, at each read, by the time since the
previous read, with the pressures last sent. Faults from the configuration are
injected on the twin's time line (seconds since ``connect()``).
"""

from __future__ import annotations

import threading

import numpy as np

from hardware.clock import Clock, MonotonicClock
from hardware.config import SimulatedGloveConfig
from hardware.driver import GloveDriver, SensorFrame, SupervisedCommand
from hardware.errors import DeviceLinkError
from hardware.faults import FaultInjector
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS
from pamcore.plant import DigitalTwin
from pamcore.plant_config import PlantConfig

MAX_STEP_S = 0.005
"""Longest single twin step; longer gaps are split so the integration stays accurate."""


class SimulatedGlove(GloveDriver):
    name = "simulated glove"

    def __init__(
        self,
        config: SimulatedGloveConfig,
        clock: Clock | None = None,
        plant: PlantConfig | None = None,
    ) -> None:
        """``plant``, if given, replaces ``config.plant``: a plant made in memory (the bench's
        robustness family) has no file."""
        self.config = config
        self._plant = plant
        self.clock = clock or MonotonicClock()
        self._twin: DigitalTwin | None = None
        self._lock = threading.Lock()
        self._cmd_a = np.zeros(N_FINGERS)
        self._cmd_b = np.zeros(N_FINGERS)
        self._t0 = 0.0
        self._t_last = 0.0
        self._sequence = 0
        self._faults = FaultInjector(config.faults)

    @property
    def is_connected(self) -> bool:
        return self._twin is not None

    @property
    def twin(self) -> DigitalTwin:
        """The twin itself, for tests that check what the hand really did."""
        self._require_connected()
        assert self._twin is not None
        return self._twin

    def connect(self) -> None:
        plant = self._plant
        if plant is None:
            plant = (
                PlantConfig.paper_twin()
                if self.config.plant is None
                else PlantConfig.load(self.config.plant)
            )
        patient = None if self.config.patient is None else self.config.patient.parameters()
        # A spare twin steps once first: numba compiles (or loads from its cache) the
        # twin's kernels here, not in the control loop's first period, which a cold cache
        # (a fresh install) made seconds late.
        spare = DigitalTwin(plant, self.config.seed, patient)
        spare.step(np.zeros(N_FINGERS), np.zeros(N_FINGERS), MAX_STEP_S)
        spare.measure()
        with self._lock:
            self._twin = DigitalTwin(plant, self.config.seed, patient)
            self._t0 = self._t_last = self.clock.now()
            self._cmd_a[:] = 0.0
            self._cmd_b[:] = 0.0
            self._sequence = 0
            self._faults = FaultInjector(self.config.faults)

    def elapsed_s(self) -> float:
        """Seconds since ``connect()`` on the glove's clock."""
        return self.clock.now() - self._t0

    def read_frame(self) -> SensorFrame:
        self._require_connected()
        twin = self.twin
        with self._lock:
            now = self.clock.now()
            t = now - self._t0
            if self._faults.disconnected(t):
                raise DeviceLinkError("simulated glove: link lost (injected disconnect)")
            pa, pb = self._faults.pressures(t, self._cmd_a), self._cmd_b.copy()
            gap = now - self._t_last
            while gap > 1e-12:
                step = min(gap, MAX_STEP_S)
                twin.step(pa, pb, step)
                gap -= step
            self._t_last = now
            angles, pressures = twin.measure()
            angles = self._faults.angles(t, angles)
            self._sequence += 1
            return SensorFrame(now, self._sequence, angles, pressures, healthy=True)

    def send(self, command: SupervisedCommand) -> None:
        self._require_connected()
        with self._lock:
            self._cmd_a[:] = command.pressure_a_kpa
            self._cmd_b[:] = command.pressure_b_kpa

    def vent(self) -> None:
        with self._lock:
            self._cmd_a[:] = 0.0
            self._cmd_b[:] = 0.0

    def instruct(self, intent: FloatArray) -> None:
        """The simulated patient tries to do it (``DigitalTwin.set_intent``)."""
        self._require_connected()
        with self._lock:
            self.twin.set_intent(intent)

    @property
    def commanded_kpa(self) -> tuple[np.ndarray, np.ndarray]:
        """The pressures last sent (after a vent: zeros)."""
        with self._lock:
            return self._cmd_a.copy(), self._cmd_b.copy()

    def disconnect(self) -> None:
        if self._twin is not None:
            self.vent()
            self._twin = None

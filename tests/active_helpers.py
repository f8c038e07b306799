"""Shared set-up for active training's tests: the active loop on the twin with a patient."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hardware.active import ActiveSpec
from hardware.clock import Clock
from hardware.config import SimulatedGloveConfig, SimulatedPatientConfig
from hardware.driver import SensorFrame
from hardware.drivers.simulated import SimulatedGlove
from hardware.loop import LoopSample
from pamcore.model import FloatArray
from pamcore.patient import PatientParameters
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig

NO_FATIGUE_S = 1e5
Triple = tuple[float, float, float]


class GrowingPatientGlove(SimulatedGlove):
    """The simulated glove on a patient whose flexing capacity grows linearly from 0 to
    ``final_n_m`` over ``over_s`` seconds of the session (no fatigue)."""

    def __init__(self, clock: Clock, final_n_m: float, over_s: float) -> None:
        super().__init__(SimulatedGloveConfig(patient=SimulatedPatientConfig()), clock)
        self.final_n_m = final_n_m
        self.over_s = over_s

    def read_frame(self) -> SensorFrame:
        grown = self.final_n_m * min(1.0, self.elapsed_s() / self.over_s)
        self.twin.patient.parameters = PatientParameters(
            np.full(5, grown), np.zeros(5), NO_FATIGUE_S, NO_FATIGUE_S
        )
        return super().read_frame()


class ResistingPatientGlove(SimulatedGlove):
    """A patient who, from ``after_s`` on, pushes against the glove: extends when cued to
    close, flexes when cued to open (a co-contraction, a spasm), with ``capacity_n_m``."""

    def __init__(self, clock: Clock, capacity_n_m: float, after_s: float) -> None:
        patient = SimulatedPatientConfig(
            flexion_capacity_n_m=capacity_n_m,
            extension_capacity_n_m=capacity_n_m,
            fatigue_time_constant_s=NO_FATIGUE_S,
        )
        super().__init__(SimulatedGloveConfig(patient=patient), clock)
        self.after_s = after_s

    def instruct(self, intent: FloatArray) -> None:
        cue = np.asarray(intent)
        super().instruct(-cue if self.elapsed_s() >= self.after_s else cue)


def patient_glove(clock: Clock, capacity_n_m: float, seed: int = 0) -> SimulatedGlove:
    patient = SimulatedPatientConfig(
        flexion_capacity_n_m=capacity_n_m, fatigue_time_constant_s=NO_FATIGUE_S
    )
    return SimulatedGlove(SimulatedGloveConfig(patient=patient, seed=seed), clock)


def active_spec(target_rad: float = 1.0, repetitions: int = 10, **kw: Any) -> ActiveSpec:
    kw.setdefault("movement_s", 3.0)
    kw.setdefault("hold_s", 1.0)
    kw.setdefault("start_after_s", 3.0)
    model = pam_model(PlantConfig.paper_twin())
    return ActiveSpec.on_model(model, np.full(5, target_rad), repetitions, **kw)


def repetitions(samples: list[LoopSample]) -> list[Any]:
    """Each scored repetition once, in order."""
    out: list[Any] = []
    for s in samples:
        last = None if s.active is None else s.active.last
        if last is not None and (not out or out[-1].index != last.index):
            out.append(last)
    return out


class EmgPlayer:
    """A real LSL outlet of type ``EMG`` playing a simulated patient's EMG in real time.

    ``bursts`` are ``(start_s, end_s, activation)``; ``spikes`` ``(start_s, width_s, volts)``
    added on top, and ``artefacts`` ``(start_s, end_s, volts)`` a 3 Hz movement artefact.
    Sample k is pushed at :attr:`t0` + k / rate (``time.perf_counter``), in chunks of 10 ms.
    Playing stops after ``duration_s``, or at ``stop_at_s`` with the outlet still open (a
    stream that goes quiet).
    """

    def __init__(
        self,
        duration_s: float,
        bursts: Sequence[Triple] = (),
        spikes: Sequence[Triple] = (),
        artefacts: Sequence[Triple] = (),
        rate_hz: float = 2000.0,
        channels: int = 1,
        seed: int = 0,
        name: str | None = None,
        stop_at_s: float | None = None,
    ) -> None:
        import uuid  # noqa: PLC0415

        import pylsl  # type: ignore[import-untyped]  # noqa: PLC0415

        from pamcore.emg import simulate_emg  # noqa: PLC0415

        self.rate_hz = rate_hz
        n = int(duration_s * rate_hz)
        t = np.arange(n) / rate_hz
        act = np.zeros(n)
        for start, end, level in bursts:
            act[(t >= start) & (t < end)] = level
        x = simulate_emg(
            np.repeat(act[:, None], channels, axis=1), rate_hz, np.random.default_rng(seed)
        )
        for start, width, volts in spikes:
            x[(t >= start) & (t < start + width)] += volts
        for start, end, volts in artefacts:
            on = (t >= start) & (t < end)
            x[on] += (volts * np.sin(2 * np.pi * 3.0 * t[on]))[:, None]
        self.signal = x
        self.name = name or f"pamdash-emg-{uuid.uuid4().hex[:8]}"
        info = pylsl.StreamInfo(self.name, "EMG", channels, rate_hz, pylsl.cf_float32, self.name)
        self.outlet = pylsl.StreamOutlet(info, chunk_size=20)
        self.stop_at = n if stop_at_s is None else int(stop_at_s * rate_hz)
        self.t0 = 0.0
        self.pushed: list[tuple[int, float]] = []
        """(samples pushed so far, ``time.perf_counter()`` just after the push)."""
        self._stop = False
        self._thread: Any = None

    def start(self) -> None:
        import threading  # noqa: PLC0415
        import time  # noqa: PLC0415

        def play() -> None:
            self.t0 = time.perf_counter()
            k, step = 0, int(self.rate_hz * 0.01)
            while k < self.stop_at and not self._stop:
                due = self.t0 + (k + step) / self.rate_hz
                time.sleep(max(0.0, due - time.perf_counter()))
                chunk = self.signal[k : min(k + step, self.stop_at)]
                self.outlet.push_chunk(chunk.astype(np.float32).tolist())
                k += len(chunk)
                self.pushed.append((k, time.perf_counter()))

        self._thread = threading.Thread(target=play, name="emg-player", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop = True
        if self._thread is not None:
            self._thread.join()

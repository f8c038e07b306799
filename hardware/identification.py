"""Running the identification protocol on a glove, open loop, through the safety supervisor.

Each period: read a frame, let the supervisor check it, hand it the protocol's pressures
for this period (it caps them, limits their rise and holds at the patient's range), and
record what was read and what was sent, in the session samples' channels. It is a
:class:`~hardware.protocol_run.Protocol`: a session runs it in the loop process
(``mode: "identification"``), and :func:`record_protocol` runs it here, in the caller's
thread, for the command line.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hardware.broadcast import Subscription
from hardware.clock import Clock
from hardware.driver import GloveDriver, SensorFrame
from hardware.loop import LoopSample
from hardware.protocol_run import Protocol, ProtocolRun, ProtocolStep, ProtocolStoppedError
from hardware.safety import SafetySupervisor
from pamcore.identification import RECORDING_CHANNELS, ExcitationSchedule, Recording

__all__ = ["ExcitationProtocol", "ProtocolStoppedError", "record_protocol", "recording_of"]


class ExcitationProtocol(Protocol):
    """The schedule's pressures, one row per period, open loop; the angle is not prescribed."""

    name = "identification protocol"

    def __init__(self, schedule: ExcitationSchedule) -> None:
        self.schedule = schedule
        self.duration_s = schedule.duration_s

    def step(self, k: int, frame: SensorFrame) -> ProtocolStep | None:
        s = self.schedule
        if k >= s.t_s.shape[0]:
            return None
        return ProtocolStep(s.command_a_kpa[k], s.command_b_kpa[k])


class _Collector(Subscription[LoopSample]):
    """Keeps every sample (a run in the caller's thread), and reports progress."""

    def __init__(self, progress: Callable[[int], object] | None, every: int) -> None:
        super().__init__(1)
        self.samples: list[LoopSample] = []
        self._progress = progress
        self._every = every

    def put(self, item: LoopSample) -> None:
        self.samples.append(item)
        if self._progress and len(self.samples) % self._every == 0:
            self._progress(len(self.samples))


def recording_of(samples: list[LoopSample], source: str) -> Recording:
    """Loop samples as a recording the fit reads (``desired_rad`` NaN: open loop)."""
    t = np.array([s.t_s for s in samples])
    channels = {
        "desired_rad": np.array([s.desired_rad for s in samples]),
        "measured_rad": np.array([s.measured_rad for s in samples]),
        "command_a_kpa": np.array([s.command_a_kpa for s in samples]),
        "command_b_kpa": np.array([s.command_b_kpa for s in samples]),
        "pressure_a_kpa": np.array([s.pressure_kpa[:, 0] for s in samples]),
        "pressure_b_kpa": np.array([s.pressure_kpa[:, 1] for s in samples]),
    }
    assert tuple(channels) == RECORDING_CHANNELS
    return Recording(source, t, channels)


def record_protocol(
    driver: GloveDriver,
    supervisor: SafetySupervisor,
    schedule: ExcitationSchedule,
    clock: Clock,
    source: str = "identification",
    progress: Callable[[int], object] | None = None,
) -> Recording:
    """Run ``schedule`` on ``driver`` (connected) against absolute deadlines on ``clock``,
    in this thread, and return what was read and sent.

    ``progress`` is called with the number of periods done, once per second of protocol.

    Raises:
        ProtocolStoppedError: naming the alarm, if the supervisor latched one (the glove
            is vented), or the glove stopped answering.
    """
    dt = float(schedule.t_s[1] - schedule.t_s[0])
    run = ProtocolRun(
        driver, ExcitationProtocol(schedule), supervisor, dt, clock, stop_on_fault=True
    )
    collect = _Collector(progress, max(round(1.0 / dt), 1))
    run.samples.attach(collect)
    try:
        run.run()
    finally:
        supervisor.vent()
    samples = collect.samples
    recording = recording_of(samples[:-1] if run.finished else samples, source)
    if run.stopped_by is not None:
        raise ProtocolStoppedError(run.stopped_by, recording if samples else None)
    return recording

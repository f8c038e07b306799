"""Running the identification protocol on a glove, open loop, through the safety supervisor.

Each period: read a frame, let the supervisor check it, hand it the protocol's pressures
for this period (it caps them, limits their rise and holds at the patient's range), and
record what was read and what was sent, in the session samples' channels. A fault vents
and latches as in any session, and ends the recording.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hardware.clock import Clock
from hardware.driver import GloveDriver
from hardware.errors import HardwareError
from hardware.safety import SafetySupervisor
from pamcore.identification import RECORDING_CHANNELS, ExcitationSchedule, Recording
from pamcore.parameters import N_FINGERS


class ProtocolStoppedError(RuntimeError):
    """The supervisor latched a fault during the protocol: the recording stops there."""


def record_protocol(
    driver: GloveDriver,
    supervisor: SafetySupervisor,
    schedule: ExcitationSchedule,
    clock: Clock,
    source: str = "identification",
    progress: Callable[[int], object] | None = None,
) -> Recording:
    """Run ``schedule`` on ``driver`` (connected) against absolute deadlines on ``clock``.

    ``desired_rad`` is NaN: the protocol prescribes pressures, not angles. ``progress``
    is called with the number of periods done, once per second of protocol.

    Raises:
        ProtocolStoppedError: naming the alarm, if the supervisor latched one.
    """
    n = schedule.t_s.shape[0]
    dt = float(schedule.t_s[1] - schedule.t_s[0])
    channels = {name: np.full((n, N_FINGERS), np.nan) for name in RECORDING_CHANNELS}
    t = np.empty(n)
    t0 = clock.now()
    per_second = max(round(1.0 / dt), 1)
    try:
        for k in range(n):
            clock.sleep_until(t0 + k * dt)
            frame = driver.read_frame()
            supervisor.check_frame(frame)
            pressures = np.asarray(frame.pressures_kpa)
            sent = supervisor.command(schedule.command_a_kpa[k], schedule.command_b_kpa[k],
                                      frame.angles_rad, pressures)  # fmt: skip
            t[k] = frame.timestamp_s - t0
            channels["measured_rad"][k] = frame.angles_rad
            channels["pressure_a_kpa"][k] = pressures[:, 0]
            channels["pressure_b_kpa"][k] = pressures[:, 1]
            if sent is None:
                fault = supervisor.fault
                raise ProtocolStoppedError(
                    f"the safety supervisor stopped the protocol at t = {t[k]:.2f} s: "
                    f"{fault.message if fault else 'vented'}"
                )
            channels["command_a_kpa"][k] = sent.pressure_a_kpa
            channels["command_b_kpa"][k] = sent.pressure_b_kpa
            if progress and (k + 1) % per_second == 0:
                progress(k + 1)
    except HardwareError as exc:
        supervisor.link_lost(str(exc))
        raise ProtocolStoppedError(f"the glove stopped answering: {exc}") from None
    finally:
        supervisor.vent()
    return Recording(source, t, channels)

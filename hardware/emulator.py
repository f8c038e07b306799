"""A firmware emulator: the pamcore digital twin behind the serial protocol, on a pseudo-terminal.

:class:`GloveEmulator` does what the glove's microcontroller does
(``docs/serial-protocol.md``): it streams FRAME packets at a fixed rate, applies
COMMAND with its own pressure cap, vents on VENT and when the host goes silent,
and keeps running after a bad packet (it only flags it: faulting is the host's
job). The twin runs in real time in a thread; the host talks to the pty's slave
end, ``device_path``, with pyserial exactly as to a USB serial glove, from the
same process (tests) or another (``pamdash glove emulate``).

Where a Python thread differs from a microcontroller, the emulator takes the
firmware's side: time its own thread was not scheduled does not count towards
the host's silence (a firmware never stalls), and frames the host does not read
are dropped whole rather than queued without end.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty
from collections.abc import Sequence
from types import TracebackType
from typing import Literal

import numpy as np
from cobs import cobs

from hardware.calibration import FingerFlexCalibration, FlexCalibration
from hardware.config import FaultSpec
from hardware.drivers.simulated import MAX_STEP_S
from hardware.faults import FaultInjector
from hardware.protocol import (
    DELIMITER,
    DEVICE_SILENCE_VENT_S,
    FIRMWARE_CAP_A_KPA,
    FIRMWARE_CAP_B_KPA,
    HOST_MESSAGES,
    PRESSURE_LSB_KPA,
    SEQUENCE_MODULUS,
    Command,
    Frame,
    Message,
    PacketDecoder,
    ProtocolError,
    Status,
    Vent,
    encode,
)
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS
from pamcore.plant import DigitalTwin
from pamcore.plant_config import PlantConfig

MAX_RATE_HZ = 10_000.0
"""Fastest frame rate the emulator accepts; a Python thread cannot keep up beyond it."""
FIRMWARE_CAPS_KPA = np.array([FIRMWARE_CAP_A_KPA, FIRMWARE_CAP_B_KPA])
"""The firmware's cap per chamber (A, B), kPa, broadcast over the ``(5, 2)`` pressures."""
INVERSE_TABLE_POINTS = 513
"""Angles per finger at which ``FingerFlexCalibration.raw`` is tabulated, then interpolated."""
BACKLOG_LIMIT_BYTES = 256
"""Unsent bytes beyond which new frames are dropped: a host that does not read loses frames,
as a UART's would, but never half a packet."""
STALL_SLACK_S = 0.002
"""Loop overrun beyond which the emulator counts itself as stalled, s (see ``_discount_stall``)."""
_COUNTS_MAX = 0xFFFF
_TIMESTAMP_MODULUS = 1 << 32

CorruptionKind = Literal["crc", "framing"]


class _InverseFlex:
    """Angle → raw counts per finger: ``FingerFlexCalibration.raw`` tabulated once.

    ``raw()`` rebuilds its search grid on every call (about 0.1 ms); at 1 kHz for
    five fingers that would be half the frame period.
    """

    def __init__(self, calibration: FlexCalibration) -> None:
        tables: dict[int, tuple[FloatArray, FloatArray]] = {}
        self._tables: list[tuple[FloatArray, FloatArray]] = []
        for finger in calibration.fingers:
            if id(finger) not in tables:  # FlexCalibration.linear() shares one finger
                tables[id(finger)] = self._tabulate(finger)
            self._tables.append(tables[id(finger)])

    @staticmethod
    def _tabulate(finger: FingerFlexCalibration) -> tuple[FloatArray, FloatArray]:
        ends = finger.angle(np.array([finger.raw_min, finger.raw_max]))
        angles = np.linspace(float(ends.min()), float(ends.max()), INVERSE_TABLE_POINTS)
        return angles, np.array([finger.raw(float(a)) for a in angles])

    def counts(self, angles_rad: FloatArray) -> tuple[int, ...]:
        """Raw readings of five angles, rad; clamped to the calibrated range, as ``raw()``."""
        raw = [
            np.interp(a, grid, table)
            for a, (grid, table) in zip(angles_rad, self._tables, strict=True)
        ]
        # A dropped-out sensor (NaN) reads the ADC's rail, far off any calibration.
        counts = np.nan_to_num(np.rint(raw), nan=_COUNTS_MAX)
        return tuple(int(c) for c in np.clip(counts, 0, _COUNTS_MAX))


class GloveEmulator:
    """The glove's firmware, emulated on a pseudo-terminal. Use ``start()``/``stop()`` or ``with``.

    Args:
        plant: the twin's plant; the calibrated paper twin when ``None``.
        seed: the twin's random seed (sensor noise, pressure ripple).
        rate_hz: FRAME packets per second.
        calibration: the flex sensors the firmware pretends to have; its inverse
            turns the twin's angles into raw counts. ``FlexCalibration.linear()``
            when ``None``, which is also ``SerialGloveConfig``'s default.
        faults: injected as the simulated glove injects them (:mod:`hardware.faults`),
            on the time line since ``start()``; a dropped-out sensor reads the ADC's
            rail, a disconnect stops all frames.
    """

    def __init__(
        self,
        plant: PlantConfig | None = None,
        *,
        seed: int = 0,
        rate_hz: float = 1000.0,
        calibration: FlexCalibration | None = None,
        faults: Sequence[FaultSpec] = (),
    ) -> None:
        if not 0.0 < rate_hz <= MAX_RATE_HZ:
            raise ValueError(f"rate_hz must be in (0, {MAX_RATE_HZ:g}] Hz, got {rate_hz}")
        self.plant = plant or PlantConfig.paper_twin()
        self.seed = seed
        self.rate_hz = rate_hz
        self._flex = _InverseFlex(calibration or FlexCalibration.linear())
        self._fault_specs = tuple(faults)
        self._faults = FaultInjector(self._fault_specs)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master_fd = -1
        self._slave_fd = -1
        self._device_path: str | None = None
        self._reset_firmware()

    def _reset_firmware(self) -> None:
        """Power-up state: vented, no host heard yet, counters at zero."""
        self._twin = DigitalTwin(self.plant, self.seed)
        self._decoder = PacketDecoder(HOST_MESSAGES)
        self._applied_kpa = np.zeros((N_FINGERS, 2))
        self._holding_command = False
        self._timed_out = False
        self._capped = False
        self._bad_packet_pending = False
        self._acked_sequence = 0
        self._sequence = 0
        self._t0_s = self._t_twin_s = self._last_host_s = time.perf_counter()
        self._backlog = bytearray()
        self._corruption: CorruptionKind | None = None
        self._muted = False
        self.frames_sent = 0
        """FRAME packets handed to the pty."""
        self.frames_dropped = 0
        """FRAME packets not sent because the host was not reading (the pty was full)."""
        self.bad_packets = 0
        """Host packets that failed their checks and were ignored."""

    # --- life cycle -------------------------------------------------------------------------

    @property
    def device_path(self) -> str:
        """The pty the host opens, e.g. ``/dev/pts/3``."""
        if self._device_path is None:
            raise RuntimeError("the emulator is not running; call start() first")
        return self._device_path

    @property
    def is_running(self) -> bool:
        return self._thread is not None

    def start(self) -> None:
        """Open the pty and start streaming frames. Returns once the first frame can go out."""
        if self._thread is not None:
            return
        self._reset_firmware()
        # Compile (or load from numba's cache) the twin's kernels now, not in the first
        # frame period, where a host waiting read_timeout_s for a frame would give up.
        self._twin.step(self._applied_kpa[:, 0], self._applied_kpa[:, 1], 1e-4)
        self._twin.measure()
        self._twin.reset()
        self._master_fd, self._slave_fd = os.openpty()
        # Raw: no echo, no line editing, no CR/LF translation; binary packets pass untouched.
        # The emulator holds the slave open so the settings stay and the master never
        # reads EIO between host sessions.
        tty.setraw(self._slave_fd)
        os.set_blocking(self._master_fd, False)
        self._device_path = os.ttyname(self._slave_fd)
        self._stop.clear()
        self._t0_s = self._t_twin_s = self._last_host_s = time.perf_counter()
        self._faults = FaultInjector(self._fault_specs)  # a fresh time line from now
        self._thread = threading.Thread(target=self._run, name="glove-emulator", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the firmware and close the pty: the host's line goes dead. Safe to call twice."""
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join()
        self._thread = None
        for fd in (self._master_fd, self._slave_fd):
            with contextlib.suppress(OSError):
                os.close(fd)
        self._master_fd = self._slave_fd = -1
        self._device_path = None

    def __enter__(self) -> GloveEmulator:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # --- test hooks and inspection ----------------------------------------------------------

    def inject_corruption(self, kind: CorruptionKind = "crc") -> None:
        """Spoil the next frame on the wire: ``"crc"`` flips its CRC, ``"framing"`` sends
        bytes that are not valid COBS. The firmware itself carries on."""
        with self._lock:
            self._corruption = kind

    def set_muted(self, muted: bool) -> None:
        """Keep running but send nothing (a hung USB bridge): the host sees silence."""
        with self._lock:
            self._muted = muted

    @property
    def status(self) -> Status:
        """The status the next frame will carry."""
        with self._lock:
            return self._status()

    @property
    def started_at_s(self) -> float:
        """When ``start()`` ran, on ``time.perf_counter``: the faults' time zero."""
        return self._t0_s

    @property
    def applied_pressures_kpa(self) -> FloatArray:
        """The valve set-points in force after the cap, ``(5, 2)`` (A, B), kPa."""
        with self._lock:
            return self._applied_kpa.copy()

    # --- the firmware -----------------------------------------------------------------------

    def _run(self) -> None:
        period_s = 1.0 / self.rate_hz
        next_tick_s = woke_s = time.perf_counter()
        fd = self._master_fd
        while not self._stop.is_set():
            wait_s = max(next_tick_s - time.perf_counter(), 0.0)
            # Wake on host bytes at once, so a command acts without waiting for the tick.
            select.select([fd], [], [], wait_s)
            previous_s, woke_s = woke_s, time.perf_counter()
            self._discount_stall(woke_s - previous_s - wait_s)
            # Bytes that came while this thread was descheduled are taken before the silence
            # timer is judged, as a UART interrupt would have taken them in time.
            self._receive(fd)
            now_s = time.perf_counter()
            if now_s < next_tick_s:
                continue
            with self._lock:
                self._tick(now_s)
            next_tick_s += period_s
            if now_s - next_tick_s > period_s:
                # Fell behind: skip ticks rather than send a burst, as a timer-driven
                # firmware would.
                next_tick_s = now_s + period_s

    def _discount_stall(self, overrun_s: float) -> None:
        """Keep the emulator's own stalls out of the host's silence.

        A loop iteration takes its select wait plus ~0.1 ms; more means this
        thread was not scheduled. A real firmware never stalls, and a host
        waiting for the frames that did not come cannot be blamed for the
        silence: on a busy machine it would vent a healthy session.
        """
        stall_s = overrun_s - STALL_SLACK_S
        if stall_s > 0.0:
            with self._lock:
                self._last_host_s += stall_s

    def _receive(self, fd: int) -> None:
        try:
            data = os.read(fd, 4096)
        except OSError:  # BlockingIOError, or EIO on a hung-up pty: nothing to read
            return
        received_s = time.perf_counter()
        with self._lock:
            messages = self._decoder.feed(data)
            while True:
                try:
                    for message in messages:
                        self._handle(message, received_s)
                    break
                except ProtocolError:
                    # A real firmware cannot report what was wrong, only that something was.
                    self.bad_packets += 1
                    self._bad_packet_pending = True
                    messages = self._decoder.feed(b"")

    def _handle(self, message: Message, now_s: float) -> None:
        self._advance(now_s)  # the old set-points act until this instant
        self._last_host_s = now_s
        self._acked_sequence = message.sequence
        if isinstance(message, Command):
            requested = message.pressures_kpa
            self._applied_kpa = np.minimum(requested, FIRMWARE_CAPS_KPA)
            self._capped = bool(np.any(requested > FIRMWARE_CAPS_KPA))
            self._holding_command = True
            self._timed_out = False
        elif isinstance(message, Vent):
            self._vent()
            self._timed_out = False
        # A HEARTBEAT (or any valid packet) only restarts the silence timer, above.

    def _vent(self) -> None:
        self._applied_kpa = np.zeros((N_FINGERS, 2))
        self._holding_command = False
        self._capped = False

    def _advance(self, now_s: float) -> None:
        """Step the twin in real time up to ``now_s`` with the set-points in force."""
        gap_s = now_s - self._t_twin_s
        while gap_s > 1e-9:
            step_s = min(gap_s, MAX_STEP_S)
            applied_a = self._faults.pressures(now_s - self._t0_s, self._applied_kpa[:, 0])
            self._twin.step(applied_a, self._applied_kpa[:, 1], step_s)
            gap_s -= step_s
        self._t_twin_s = max(self._t_twin_s, now_s)

    def _status(self) -> Status:
        status = Status(0)
        if not self._holding_command:
            status |= Status.VENTED
        if self._timed_out:
            status |= Status.VENTED_BY_TIMEOUT
        if self._capped:
            status |= Status.PRESSURE_CAPPED
        if self._bad_packet_pending:
            status |= Status.BAD_PACKET_SEEN
        return status

    def _tick(self, now_s: float) -> None:
        silent_since_s = self._last_host_s + DEVICE_SILENCE_VENT_S
        if self._holding_command and now_s > silent_since_s:
            # Silence while vented is harmless: only a held command times out.
            self._advance(silent_since_s)
            self._vent()
            self._timed_out = True
        self._advance(now_s)
        angles_rad, pressures_kpa = self._twin.measure()
        angles_rad = self._faults.angles(now_s - self._t0_s, angles_rad)
        hpa = np.clip(np.rint(pressures_kpa.ravel() / PRESSURE_LSB_KPA), 0, _COUNTS_MAX)
        frame = Frame(
            sequence=self._sequence,
            timestamp_us=round((now_s - self._t0_s) * 1e6) % _TIMESTAMP_MODULUS,
            flex_counts=self._flex.counts(angles_rad),
            pressures_hpa=tuple(int(v) for v in hpa),
            status=self._status(),
            acked_sequence=self._acked_sequence,
        )
        # The sequence advances even for a frame that never leaves: the host sees the gap.
        self._sequence = (self._sequence + 1) % SEQUENCE_MODULUS
        if self._faults.disconnected(now_s - self._t0_s):
            return  # the glove has gone silent
        if self._transmit(self._spoil(encode(frame))):
            self._bad_packet_pending = False

    def _spoil(self, packet: bytes) -> bytes:
        kind, self._corruption = self._corruption, None
        if kind == "crc":
            raw = bytearray(cobs.decode(packet[:-1]))
            raw[-1] ^= 0xFF
            return bytes(cobs.encode(bytes(raw))) + DELIMITER
        if kind == "framing":
            return b"\x05\x01\x02" + DELIMITER  # a code byte promising 4 bytes, followed by 2
        return packet

    def _transmit(self, packet: bytes) -> bool:
        """Queue a packet and write what the pty takes; false if it was not sent."""
        if self._muted:
            return False
        if len(self._backlog) > BACKLOG_LIMIT_BYTES:
            self.frames_dropped += 1
            self._flush()
            return False
        self._backlog += packet
        self._flush()
        self.frames_sent += 1
        return True

    def _flush(self) -> None:
        try:
            written = os.write(self._master_fd, self._backlog)
        except BlockingIOError:
            return
        except OSError:  # the pty is gone: nobody will read these bytes
            self._backlog.clear()
            return
        del self._backlog[:written]

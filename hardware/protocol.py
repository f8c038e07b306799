"""The glove's serial wire protocol (``docs/serial-protocol.md``): messages, packets, framing.

A packet is ``type (u8) | sequence (u16) | payload | CRC (u16)``, little-endian,
with CRC-16/CCITT-FALSE over everything before it; on the wire it is COBS-encoded
and ended by one ``0x00``. COBS comes from the ``cobs`` package and the CRC from
:func:`binascii.crc_hqx`, so neither is written by hand here.

Messages are frozen dataclasses in wire units (integers: 1 hPa = 0.1 kPa, ADC
counts, µs), so a round trip is exact; they convert to and from kPa arrays.
:class:`PacketDecoder` takes the byte stream in chunks of any size and raises
:class:`ProtocolError` on the first bad packet: the host treats that as a fault.
"""

from __future__ import annotations

import binascii
import enum
import struct
from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass
from typing import ClassVar, Self

import numpy as np
from cobs import cobs

from hardware.errors import DeviceLinkError
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

DELIMITER = b"\x00"
"""Ends every packet; COBS guarantees it appears nowhere else."""
SEQUENCE_MODULUS = 1 << 16
"""Sequence numbers are u16 and wrap to 0 after 65535."""
PRESSURE_LSB_KPA = 0.1
"""One pressure count on the wire: 0.1 kPa (1 hPa)."""
N_CHAMBERS = 2 * N_FINGERS
"""Pressures on the wire, in this order: thumb A, thumb B, index A, ..., little B."""
CRC_INITIAL = 0xFFFF
"""``crc_hqx`` with this initial value is CRC-16/CCITT-FALSE (check value 0x29B1)."""

FIRMWARE_CAP_A_KPA = 185.0
"""The firmware's own limit on chamber A, above the safety supervisor's 180 kPa."""
FIRMWARE_CAP_B_KPA = 62.0
"""The firmware's own limit on chamber B, above the safety supervisor's 60 kPa."""
HOST_MAX_SILENCE_S = 0.05
"""The host sends some valid packet at least this often while chambers may be pressurised."""
DEVICE_SILENCE_VENT_S = 0.1
"""The firmware vents when no valid host packet arrived for this long."""


class ProtocolError(DeviceLinkError):
    """A packet failed its framing, length, type or CRC check; the message names which."""


class MessageType(enum.IntEnum):
    """The packet's first byte. The high bit is set on device → host messages."""

    COMMAND = 0x01
    VENT = 0x02
    HEARTBEAT = 0x03
    FRAME = 0x81


class Status(enum.IntFlag):
    """A FRAME's status byte. Bits 4-7 are reserved and must be zero."""

    VENTED = 0x01
    """The valves are commanded to 0 kPa (power-up, VENT, or the silence timeout)."""
    VENTED_BY_TIMEOUT = 0x02
    """The firmware vented because the host went silent; cleared by COMMAND or VENT."""
    PRESSURE_CAPPED = 0x04
    """The command in force asked for more than the firmware cap, which was applied instead."""
    BAD_PACKET_SEEN = 0x08
    """A host packet failed its checks since the previous FRAME, and was ignored."""


FAULT_FLAGS = Status.VENTED_BY_TIMEOUT | Status.PRESSURE_CAPPED | Status.BAD_PACKET_SEEN
"""Status bits that make a frame unhealthy (``VENTED`` alone is the safe state, not a fault)."""
_KNOWN_STATUS = Status.VENTED | FAULT_FLAGS

_U16_MAX = 0xFFFF
_HEADER = struct.Struct("<BH")
_CRC = struct.Struct("<H")


def _check_uints(name: str, values: Sequence[int], count: int, bits: int) -> None:
    if len(values) != count:
        raise ValueError(f"{name} must have {count} values, got {len(values)}")
    limit = 1 << bits
    for v in values:
        if not 0 <= v < limit:
            raise ValueError(f"{name} values must be in [0, {limit - 1}], got {v}")


def _kpa_to_hpa(pressures_kpa: FloatArray, name: str) -> tuple[int, ...]:
    p = np.asarray(pressures_kpa, dtype=np.float64)
    top = _U16_MAX * PRESSURE_LSB_KPA
    if p.shape != (N_FINGERS, 2) or not np.all(np.isfinite(p)) or np.any(p < 0) or np.any(p > top):
        raise ValueError(f"{name} must be (5, 2) finite pressures in [0, {top:g}] kPa")
    return tuple(int(v) for v in np.rint(p.ravel() / PRESSURE_LSB_KPA))


def _hpa_to_kpa(pressures_hpa: tuple[int, ...]) -> FloatArray:
    return np.asarray(pressures_hpa, dtype=np.float64).reshape(N_FINGERS, 2) * PRESSURE_LSB_KPA


@dataclass(frozen=True)
class _Message:
    """Fields shared by every message; subclasses set ``TYPE`` and ``LAYOUT``."""

    TYPE: ClassVar[MessageType]
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<")
    sequence: int
    """The sender's packet counter, u16, +1 per packet it sends, wrapping to 0."""

    def __post_init__(self) -> None:
        _check_uints("sequence", (self.sequence,), 1, 16)

    def payload_values(self) -> tuple[int, ...]:
        """The payload's integers, in ``LAYOUT`` order."""
        return ()

    @classmethod
    def from_payload_values(cls, sequence: int, values: tuple[int, ...]) -> Self:
        """Build the message from a sequence number and the unpacked payload."""
        return cls(sequence)


@dataclass(frozen=True)
class Command(_Message):
    """Host → device: set the ten chamber pressures (the firmware caps them)."""

    TYPE: ClassVar[MessageType] = MessageType.COMMAND
    LAYOUT: ClassVar[struct.Struct] = struct.Struct(f"<{N_CHAMBERS}H")
    pressures_hpa: tuple[int, ...]
    """Ten set-points, 1 hPa (0.1 kPa) each, A then B per finger, thumb to little."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_uints("pressures_hpa", self.pressures_hpa, N_CHAMBERS, 16)

    @classmethod
    def from_kpa(
        cls, sequence: int, pressure_a_kpa: FloatArray, pressure_b_kpa: FloatArray
    ) -> Command:
        """A command from chamber-A and chamber-B pressures, ``(5,)`` each, kPa.

        Rounded to the wire's 0.1 kPa; a value the wire cannot carry is a ``ValueError``.
        """
        stacked = np.column_stack([np.asarray(pressure_a_kpa), np.asarray(pressure_b_kpa)])
        return cls(sequence, _kpa_to_hpa(stacked, "pressures"))

    @property
    def pressures_kpa(self) -> FloatArray:
        """The set-points as ``(5, 2)`` (A, B) kPa."""
        return _hpa_to_kpa(self.pressures_hpa)

    def payload_values(self) -> tuple[int, ...]:
        return self.pressures_hpa

    @classmethod
    def from_payload_values(cls, sequence: int, values: tuple[int, ...]) -> Self:
        return cls(sequence, values)


@dataclass(frozen=True)
class Vent(_Message):
    """Host → device: vent every chamber now (the chambers stay vented until a COMMAND)."""

    TYPE: ClassVar[MessageType] = MessageType.VENT


@dataclass(frozen=True)
class Heartbeat(_Message):
    """Host → device: nothing changes; only shows the host is alive."""

    TYPE: ClassVar[MessageType] = MessageType.HEARTBEAT


@dataclass(frozen=True)
class Frame(_Message):
    """Device → host: one sample of the sensors, sent at the firmware's frame rate."""

    TYPE: ClassVar[MessageType] = MessageType.FRAME
    LAYOUT: ClassVar[struct.Struct] = struct.Struct(f"<I{N_FINGERS}H{N_CHAMBERS}HBH")
    timestamp_us: int
    """When the firmware sampled it, on its own clock, µs, u32 (wraps after ~71 min)."""
    flex_counts: tuple[int, ...]
    """The five flex sensors' raw ADC readings, thumb to little, counts."""
    pressures_hpa: tuple[int, ...]
    """Ten measured pressures, 1 hPa (0.1 kPa) each, A then B per finger."""
    status: Status
    acked_sequence: int
    """The sequence number of the last valid host packet the firmware acted on."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_uints("timestamp_us", (self.timestamp_us,), 1, 32)
        _check_uints("flex_counts", self.flex_counts, N_FINGERS, 16)
        _check_uints("pressures_hpa", self.pressures_hpa, N_CHAMBERS, 16)
        _check_uints("acked_sequence", (self.acked_sequence,), 1, 16)
        if int(self.status) & ~int(_KNOWN_STATUS):
            raise ValueError(f"status has reserved bits set: 0x{int(self.status):02X}")

    @property
    def pressures_kpa(self) -> FloatArray:
        """The measured pressures as ``(5, 2)`` (A, B) kPa."""
        return _hpa_to_kpa(self.pressures_hpa)

    def payload_values(self) -> tuple[int, ...]:
        return (
            self.timestamp_us,
            *self.flex_counts,
            *self.pressures_hpa,
            int(self.status),
            self.acked_sequence,
        )

    @classmethod
    def from_payload_values(cls, sequence: int, values: tuple[int, ...]) -> Self:
        flex_end = 1 + N_FINGERS
        pressure_end = flex_end + N_CHAMBERS
        return cls(
            sequence,
            values[0],
            values[1:flex_end],
            values[flex_end:pressure_end],
            Status(values[pressure_end]),
            values[pressure_end + 1],
        )


Message = Command | Vent | Heartbeat | Frame
HOST_MESSAGES = frozenset({MessageType.COMMAND, MessageType.VENT, MessageType.HEARTBEAT})
DEVICE_MESSAGES = frozenset({MessageType.FRAME})
_CLASSES: dict[MessageType, type[Command | Vent | Heartbeat | Frame]] = {
    cls.TYPE: cls for cls in (Command, Vent, Heartbeat, Frame)
}
_MAX_RAW_BYTES = _HEADER.size + max(c.LAYOUT.size for c in _CLASSES.values()) + _CRC.size
MAX_ENCODED_BYTES = _MAX_RAW_BYTES + _MAX_RAW_BYTES // 254 + 1
"""The longest valid packet on the wire, without its delimiter (COBS adds 1 byte per 254)."""


def encode(message: Message) -> bytes:
    """The message as it goes on the wire: COBS(packet with CRC) followed by ``0x00``."""
    body = _HEADER.pack(message.TYPE, message.sequence) + message.LAYOUT.pack(
        *message.payload_values()
    )
    packet = body + _CRC.pack(binascii.crc_hqx(body, CRC_INITIAL))
    return bytes(cobs.encode(packet)) + DELIMITER


def decode_packet(encoded: bytes) -> Message:
    """One packet from the wire, without its delimiter.

    Raises:
        ProtocolError: COBS framing, length, CRC or message type is wrong.
    """
    try:
        packet = bytes(cobs.decode(encoded))
    except cobs.DecodeError as exc:
        raise ProtocolError(f"COBS framing error in a {len(encoded)}-byte packet: {exc}") from None
    if len(packet) < _HEADER.size + _CRC.size:
        raise ProtocolError(f"packet of {len(packet)} bytes is shorter than header and CRC")
    body = packet[: -_CRC.size]
    (received,) = _CRC.unpack(packet[-_CRC.size :])
    computed = binascii.crc_hqx(body, CRC_INITIAL)
    if received != computed:
        raise ProtocolError(
            f"CRC mismatch: packet carries 0x{received:04X}, its bytes give 0x{computed:04X}"
        )
    type_code, sequence = _HEADER.unpack_from(body)
    try:
        cls = _CLASSES[MessageType(type_code)]
    except ValueError:
        raise ProtocolError(f"unknown message type 0x{type_code:02X}") from None
    payload = body[_HEADER.size :]
    if len(payload) != cls.LAYOUT.size:
        raise ProtocolError(
            f"{cls.TYPE.name} payload of {len(payload)} bytes, expected {cls.LAYOUT.size}"
        )
    try:
        return cls.from_payload_values(sequence, cls.LAYOUT.unpack(payload))
    except ValueError as exc:
        raise ProtocolError(f"{cls.TYPE.name} packet: {exc}") from None


class PacketDecoder:
    """Splits a byte stream into packets and decodes them; chunks may cut packets anywhere.

    A receiver that joins a running stream cannot know it is at a packet
    boundary, so a decoder starts unsynchronised: it drops the bytes before the
    first ``0x00``. Empty packets (consecutive ``0x00``) are idle fill and skipped.
    """

    def __init__(
        self, accepts: Collection[MessageType] = tuple(MessageType), *, synced: bool = False
    ) -> None:
        """``accepts``: the message types this end may receive; others are a ``ProtocolError``."""
        self._accepts = frozenset(accepts)
        self._buffer = bytearray()
        self._synced = synced

    def feed(self, data: bytes) -> Iterator[Message]:
        """Buffer ``data`` and iterate over the messages completed so far.

        The data is buffered at once, even if the iterator is not consumed. A
        :class:`ProtocolError` ends the iteration; the bad packet is gone and
        ``feed(b"")`` carries on with the bytes after it.
        """
        if self._synced:
            self._buffer += data
        else:
            start = data.find(DELIMITER)
            if start >= 0:
                self._buffer += data[start + 1 :]
                self._synced = True
        return self._drain()

    def _drain(self) -> Iterator[Message]:
        while (end := self._buffer.find(DELIMITER)) >= 0:
            encoded = bytes(self._buffer[:end])
            del self._buffer[: end + 1]
            if not encoded:
                continue
            message = decode_packet(encoded)
            if message.TYPE not in self._accepts:
                raise ProtocolError(f"unexpected {message.TYPE.name} packet on this end")
            yield message
        if len(self._buffer) > MAX_ENCODED_BYTES:
            size = len(self._buffer)
            self._buffer.clear()
            self._synced = False
            raise ProtocolError(
                f"no packet delimiter in {size} bytes (longest packet is {MAX_ENCODED_BYTES})"
            )


class SequenceUnwrapper:
    """A received u16 sequence number → an ever-increasing int, counting the numbers skipped."""

    def __init__(self) -> None:
        self.value: int | None = None
        """The unwrapped number of the last packet; ``None`` before the first."""
        self.lost = 0
        """Sequence numbers skipped so far: packets the sender sent that never arrived."""

    def update(self, sequence: int) -> int:
        """The unwrapped number of a packet with this wire ``sequence``.

        Raises:
            ProtocolError: the same number twice in a row (a serial line cannot duplicate).
        """
        if self.value is None:
            self.value = sequence
            return sequence
        step = (sequence - self.value) % SEQUENCE_MODULUS
        if step == 0:
            raise ProtocolError(f"sequence number {sequence} repeated")
        self.lost += step - 1
        self.value += step
        return self.value

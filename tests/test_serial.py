"""The serial glove: protocol units, and the driver against the firmware emulator over a real pty.

The emulator runs in a thread of the test process and the driver talks to it
through pyserial, as to a USB glove. Tests that must reach the firmware without
the driver (a command above the cap, a corrupt host packet) use :class:`RawHost`.
"""

from __future__ import annotations

import binascii
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import serial
from cobs import cobs
from hypothesis import given
from hypothesis import strategies as st

from hardware.calibration import FlexCalibration
from hardware.config import SerialGloveConfig
from hardware.driver import SensorFrame, SupervisedCommand
from hardware.drivers.serial_glove import SerialGlove
from hardware.emulator import GloveEmulator
from hardware.errors import DeviceLinkError, DeviceNotConnectedError, DriverConfigError
from hardware.protocol import (
    DELIMITER,
    DEVICE_MESSAGES,
    FIRMWARE_CAP_A_KPA,
    FIRMWARE_CAP_B_KPA,
    HOST_MESSAGES,
    Command,
    Frame,
    Heartbeat,
    Message,
    PacketDecoder,
    ProtocolError,
    SequenceUnwrapper,
    Status,
    Vent,
    decode_packet,
    encode,
)
from pamcore.parameters import N_FINGERS
from tests.hardware_helpers import supervised_command

# The firmware emulator is a process of its own whose frames must come within 30 ms:
# these run alone, after the rest (make test-fast).
pytestmark = pytest.mark.alone

ROOT = Path(__file__).resolve().parents[1]
READ_TIMEOUT_S = 0.1
RIPPLE_TOLERANCE_KPA = 10.0
"""The twin's pressure ripple is 2 kPa rms; 10 kPa is 5 sigma."""

FRAME = Frame(
    65535,
    4_000_000_000,
    (0, 1000, 2500, 3500, 65535),
    tuple(range(0, 2000, 200)),
    Status.VENTED | Status.BAD_PACKET_SEEN,
    258,
)
MESSAGES: list[Message] = [
    Command(0, (1800, 600, 0, 0, 1, 65535, 1000, 0, 17, 4)),
    Vent(1),
    Heartbeat(65535),
    FRAME,
]


def decode_all(decoder: PacketDecoder, data: bytes) -> list[Message]:
    return list(decoder.feed(data))


def spoil_crc(packet: bytes) -> bytes:
    raw = bytearray(cobs.decode(packet[:-1]))
    raw[-1] ^= 0x01
    return bytes(cobs.encode(bytes(raw))) + DELIMITER


# --- protocol ---------------------------------------------------------------------------------


def test_crc_is_ccitt_false() -> None:
    assert binascii.crc_hqx(b"123456789", 0xFFFF) == 0x29B1


@pytest.mark.parametrize("message", MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips(message: Message) -> None:
    wire = encode(message)
    assert wire.endswith(DELIMITER) and wire.count(DELIMITER) == 1
    assert decode_all(PacketDecoder(synced=True), wire) == [message]


def test_pressures_convert_in_the_documented_order() -> None:
    a = np.array([100.0, 120.5, 0.0, 0.0, 180.0])
    b = np.array([0.0, 20.0, 0.0, 0.0, 60.0])
    command = Command.from_kpa(3, a, b)
    assert command.pressures_hpa == (1000, 0, 1205, 200, 0, 0, 0, 0, 1800, 600)
    np.testing.assert_allclose(command.pressures_kpa, np.column_stack([a, b]))


def test_the_documented_example_is_what_encode_writes() -> None:
    text = (ROOT / "docs" / "serial-protocol.md").read_text(encoding="utf-8")
    match = re.search(r"^wire: ([0-9a-f ]+)$", text, re.MULTILINE)
    assert match is not None
    a = np.array([100.0, 120.5, 0.0, 0.0, 0.0])
    b = np.array([0.0, 20.0, 0.0, 0.0, 0.0])
    assert encode(Command.from_kpa(258, a, b)) == bytes.fromhex(match.group(1))


@pytest.mark.parametrize(
    ("wire", "says"),
    [
        (spoil_crc(encode(FRAME)), "CRC mismatch"),
        (b"\x05\x01\x02" + DELIMITER, "COBS framing error"),
        (bytes(cobs.encode(b"\x81\x00")) + DELIMITER, "shorter than header and CRC"),
    ],
)
def test_a_bad_packet_is_a_protocol_error_naming_the_problem(wire: bytes, says: str) -> None:
    with pytest.raises(ProtocolError, match=says):
        decode_all(PacketDecoder(synced=True), wire)


def _packet(body: bytes) -> bytes:
    """A well-framed packet with a correct CRC around any body (for type and length errors)."""
    crc = binascii.crc_hqx(body, 0xFFFF).to_bytes(2, "little")
    return bytes(cobs.encode(body + crc)) + DELIMITER


@pytest.mark.parametrize(
    ("body", "says"),
    [
        (b"\x7f\x00\x00", "unknown message type 0x7F"),
        (b"\x01\x00\x00" + bytes(19), "COMMAND payload of 19 bytes, expected 20"),
        (b"\x02\x00\x00\x00", "VENT payload of 1 bytes, expected 0"),
        (b"\x81\x00\x00" + Frame.LAYOUT.pack(0, *[0] * 15, 0xF0, 0), "reserved bits"),
    ],
)
def test_type_length_and_reserved_bits_are_checked(body: bytes, says: str) -> None:
    with pytest.raises(ProtocolError, match=says):
        decode_packet(_packet(body)[:-1])


def test_a_message_from_the_wrong_end_is_rejected() -> None:
    with pytest.raises(ProtocolError, match="unexpected COMMAND"):
        decode_all(PacketDecoder(DEVICE_MESSAGES, synced=True), encode(MESSAGES[0]))
    with pytest.raises(ProtocolError, match="unexpected FRAME"):
        decode_all(PacketDecoder(HOST_MESSAGES, synced=True), encode(FRAME))


@given(st.lists(st.integers(min_value=1, max_value=60), min_size=1, max_size=40))
def test_chunked_decoding_finds_every_message(cuts: list[int]) -> None:
    stream = b"".join(encode(m) for m in MESSAGES * 3)
    decoder = PacketDecoder(synced=True)
    found: list[Message] = []
    position = 0
    for size in [*cuts, len(stream)]:
        found += decode_all(decoder, stream[position : position + size])
        position += size
    assert found == MESSAGES * 3


def test_an_unsynchronised_decoder_drops_the_partial_first_packet() -> None:
    wire = encode(FRAME)
    assert decode_all(PacketDecoder(), wire[10:] + wire + wire) == [FRAME, FRAME]


def test_decoding_resumes_after_a_bad_packet() -> None:
    decoder = PacketDecoder(synced=True)
    messages = decoder.feed(encode(Vent(1)) + spoil_crc(encode(FRAME)) + encode(Vent(2)))
    assert next(messages) == Vent(1)
    with pytest.raises(ProtocolError):
        next(messages)
    assert decode_all(decoder, b"") == [Vent(2)]


def test_a_stream_without_delimiters_is_a_framing_error() -> None:
    decoder = PacketDecoder(synced=True)
    with pytest.raises(ProtocolError, match="no packet delimiter"):
        decode_all(decoder, b"\x01" * 100)
    # It resynchronises at the next delimiter.
    assert decode_all(decoder, b"\x01\x01" + DELIMITER + encode(Vent(5))) == [Vent(5)]


def test_values_the_wire_cannot_carry_are_refused() -> None:
    with pytest.raises(ValueError, match="sequence"):
        Vent(65536)
    with pytest.raises(ValueError, match="pressures"):
        Command.from_kpa(0, np.full(N_FINGERS, 7000.0), np.zeros(N_FINGERS))
    with pytest.raises(ValueError, match="pressures"):
        Command.from_kpa(0, np.full(N_FINGERS, np.nan), np.zeros(N_FINGERS))


def test_sequence_numbers_unwrap_and_gaps_count_as_lost() -> None:
    unwrapper = SequenceUnwrapper()
    assert [unwrapper.update(s) for s in (65534, 65535, 0, 1, 4)] == [
        65534,
        65535,
        65536,
        65537,
        65540,
    ]
    assert unwrapper.lost == 2
    with pytest.raises(ProtocolError, match="repeated"):
        unwrapper.update(4)


# --- the driver against the emulator ----------------------------------------------------------


@pytest.fixture
def emulator() -> Iterator[GloveEmulator]:
    with GloveEmulator(seed=1) as emulator:
        yield emulator


@pytest.fixture
def glove(emulator: GloveEmulator) -> Iterator[SerialGlove]:
    driver = SerialGlove(
        SerialGloveConfig(port=emulator.device_path, read_timeout_s=READ_TIMEOUT_S)
    )
    driver.connect()
    yield driver
    driver.disconnect()


def pressures(a_kpa: float, b_kpa: float = 0.0) -> SupervisedCommand:
    return supervised_command(a_kpa, b_kpa)


def run(
    glove: SerialGlove,
    seconds: float,
    command: SupervisedCommand | None = None,
    until: Callable[[SensorFrame], bool] | None = None,
    statuses: list[Status] | None = None,
) -> list[SensorFrame]:
    """Read frames for ``seconds`` (sending ``command`` before each), or until ``until``.

    ``statuses`` collects each read's ``last_status``.
    """
    frames: list[SensorFrame] = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        if command is not None:
            glove.send(command)
        frames.append(glove.read_frame())
        if statuses is not None:
            statuses.append(glove.last_status)
        if until is not None and until(frames[-1]):
            break
    return frames


@pytest.mark.realtime
def test_frames_stream_and_read_straight_fingers_at_rest(glove: SerialGlove) -> None:
    frames = run(glove, 0.3)
    assert glove.frames_received >= 200  # 1 kHz for 0.3 s, with slack for a busy machine
    assert glove.frames_lost == 0
    sequences = [f.sequence for f in frames]
    assert sequences == sorted(set(sequences))
    for frame in frames:
        assert frame.healthy
        np.testing.assert_allclose(frame.angles_rad, 0.0, atol=0.05)
        assert np.all(frame.pressures_kpa < RIPPLE_TOLERANCE_KPA)
    assert glove.last_status == Status.VENTED


@pytest.mark.realtime
def test_chamber_a_pressure_bends_the_fingers_and_vent_releases_them(glove: SerialGlove) -> None:
    inflate = pressures(100.0)
    frames = run(
        glove,
        2.0,
        inflate,
        until=lambda f: bool(np.all(f.pressures_kpa[:, 0] > 85.0) and np.all(f.angles_rad > 0.15)),
    )
    last = frames[-1]
    assert np.all(last.pressures_kpa[:, 0] > 85.0), last.pressures_kpa
    assert np.all(last.angles_rad > 0.15), last.angles_rad
    assert np.all(last.pressures_kpa[:, 1] < RIPPLE_TOLERANCE_KPA)
    assert last.healthy and glove.last_status == Status(0)

    glove.vent()
    # The worn finger lags its chamber (the twin's damping, docs/plant.md): wait until
    # both the pressures and the fingers have come down, 2 s at most.
    frames = run(
        glove,
        2.0,
        until=lambda f: bool(
            np.all(f.pressures_kpa < 5.0) and np.all(f.angles_rad < last.angles_rad)
        ),
    )
    assert np.all(frames[-1].pressures_kpa < 5.0), frames[-1].pressures_kpa
    assert glove.last_status == Status.VENTED
    assert np.all(frames[-1].angles_rad < last.angles_rad)


@pytest.mark.realtime
def test_a_command_within_the_software_caps_is_not_capped(glove: SerialGlove) -> None:
    statuses: list[Status] = []
    frames = run(glove, 1.0, pressures(179.0, 59.0), statuses=statuses)
    assert not any(s & Status.PRESSURE_CAPPED for s in statuses)
    np.testing.assert_allclose(frames[-1].pressures_kpa[:, 0], 179.0, atol=RIPPLE_TOLERANCE_KPA)
    np.testing.assert_allclose(frames[-1].pressures_kpa[:, 1], 59.0, atol=RIPPLE_TOLERANCE_KPA)


class RawHost:
    """The host end without the driver: any bytes out, decoded frames in."""

    def __init__(self, path: str) -> None:
        self.port = serial.Serial(path, 1_000_000, timeout=0.01)
        self.port.reset_input_buffer()
        self.port.write(DELIMITER)
        self.decoder = PacketDecoder(DEVICE_MESSAGES)
        # The decoder drops the stream up to its first delimiter, which may end a whole
        # frame: read a little first, so the test's own frames are all seen.
        self.frames(0.02)

    def frames(self, seconds: float, keepalive: bytes = b"") -> list[Frame]:
        """Frames for ``seconds``, writing ``keepalive`` every 20 ms (the heartbeat rule)."""
        found: list[Frame] = []
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            if keepalive:
                self.port.write(keepalive)
            stop = time.perf_counter() + 0.02
            while time.perf_counter() < stop:
                chunk = bytes(self.port.read(max(1, int(self.port.in_waiting))))
                found += [m for m in self.decoder.feed(chunk) if isinstance(m, Frame)]
        return found

    def close(self) -> None:
        self.port.close()


@pytest.fixture
def raw_host(emulator: GloveEmulator) -> Iterator[RawHost]:
    host = RawHost(emulator.device_path)
    yield host
    host.close()


@pytest.mark.realtime
def test_the_firmware_caps_a_command_above_its_limits(
    emulator: GloveEmulator, raw_host: RawHost
) -> None:
    command = Command.from_kpa(9, np.full(N_FINGERS, 250.0), np.full(N_FINGERS, 100.0))
    frames = raw_host.frames(1.2, keepalive=encode(command))
    acted = [f for f in frames if f.acked_sequence == 9]
    assert acted and all(f.status & Status.PRESSURE_CAPPED for f in acted)
    measured = np.array([f.pressures_kpa for f in acted])
    assert measured[:, :, 0].max() <= FIRMWARE_CAP_A_KPA + RIPPLE_TOLERANCE_KPA
    assert measured[:, :, 1].max() <= FIRMWARE_CAP_B_KPA + RIPPLE_TOLERANCE_KPA
    np.testing.assert_allclose(measured[-1, :, 0], FIRMWARE_CAP_A_KPA, atol=RIPPLE_TOLERANCE_KPA)
    np.testing.assert_allclose(
        emulator.applied_pressures_kpa, [[FIRMWARE_CAP_A_KPA, FIRMWARE_CAP_B_KPA]] * N_FINGERS
    )


@pytest.mark.realtime
def test_a_bad_host_packet_is_flagged_and_the_firmware_carries_on(
    emulator: GloveEmulator, raw_host: RawHost
) -> None:
    raw_host.port.write(b"\x05\x01\x02" + DELIMITER + spoil_crc(encode(Vent(1))))
    frames = raw_host.frames(0.2)
    flagged = [i for i, f in enumerate(frames) if f.status & Status.BAD_PACKET_SEEN]
    assert flagged, "no frame reported the bad packets"
    assert emulator.bad_packets == 2
    assert len(frames) - flagged[-1] > 50  # streaming went on, without the flag
    assert not frames[-1].status & Status.BAD_PACKET_SEEN


@pytest.mark.realtime
def test_silence_while_pressurised_vents_within_150_ms(glove: SerialGlove) -> None:
    run(glove, 0.3, pressures(100.0))
    last_sent_s = time.perf_counter()
    frames = run(glove, 0.5, until=lambda _: bool(glove.last_status & Status.VENTED_BY_TIMEOUT))
    assert glove.last_status & Status.VENTED_BY_TIMEOUT
    assert 0.095 <= frames[-1].timestamp_s - last_sent_s <= 0.15
    assert not frames[-1].healthy
    frames = run(glove, 1.5, until=lambda f: bool(np.all(f.pressures_kpa < 10.0)))
    assert np.all(frames[-1].pressures_kpa < 10.0)
    # Only a new COMMAND resumes (and clears the flag).
    run(glove, 0.05, pressures(20.0))
    assert glove.last_status == Status(0)


@pytest.mark.realtime
@pytest.mark.parametrize(("kind", "says"), [("crc", "CRC mismatch"), ("framing", "COBS")])
def test_a_corrupt_frame_faults_the_link_until_reconnect(
    emulator: GloveEmulator, glove: SerialGlove, kind: str, says: str
) -> None:
    run(glove, 0.05)
    emulator.inject_corruption("crc" if kind == "crc" else "framing")
    with pytest.raises(DeviceLinkError, match=says):
        run(glove, 0.5)
    with pytest.raises(DeviceLinkError, match="faulted earlier"):
        glove.read_frame()
    with pytest.raises(DeviceLinkError):
        glove.send(pressures(50.0))
    glove.vent()  # never raises
    assert emulator.is_running  # the firmware carried on; only the host faults
    glove.connect()
    assert glove.read_frame().healthy


@pytest.mark.realtime
def test_a_dead_line_fails_the_read_within_the_timeout(
    emulator: GloveEmulator, glove: SerialGlove
) -> None:
    run(glove, 0.05)
    emulator.stop()
    start = time.perf_counter()
    with pytest.raises(DeviceLinkError):
        run(glove, 1.0)
    assert time.perf_counter() - start <= READ_TIMEOUT_S + 0.05
    glove.vent()
    glove.disconnect()


@pytest.mark.realtime
def test_a_silent_glove_fails_the_read_after_the_timeout(
    emulator: GloveEmulator, glove: SerialGlove
) -> None:
    run(glove, 0.05)
    emulator.set_muted(True)
    start = time.perf_counter()
    with pytest.raises(DeviceLinkError, match="silent"):
        run(glove, 1.0)
    assert time.perf_counter() - start <= READ_TIMEOUT_S + 0.05


def test_a_missing_device_fails_connect_naming_the_port() -> None:
    glove = SerialGlove(SerialGloveConfig(port="/dev/pamdash-no-such-glove"))
    with pytest.raises(DriverConfigError, match="no device at /dev/pamdash-no-such-glove"):
        glove.connect()
    assert not glove.is_connected


def test_a_port_without_firmware_fails_connect() -> None:
    master, slave = os.openpty()
    try:
        glove = SerialGlove(SerialGloveConfig(port=os.ttyname(slave), read_timeout_s=0.05))
        with pytest.raises(DeviceLinkError, match="no frame acknowledged the VENT"):
            glove.connect()
        assert not glove.is_connected
    finally:
        os.close(master)
        os.close(slave)


@pytest.mark.realtime
def test_disconnect_vents_and_is_safe_twice(emulator: GloveEmulator, glove: SerialGlove) -> None:
    run(glove, 0.1, pressures(80.0))
    glove.disconnect()
    deadline = time.perf_counter() + 0.2
    while np.any(emulator.applied_pressures_kpa > 0) and time.perf_counter() < deadline:
        time.sleep(0.005)
    assert np.all(emulator.applied_pressures_kpa == 0)
    glove.disconnect()
    with pytest.raises(DeviceNotConnectedError):
        glove.read_frame()


@pytest.mark.realtime
def test_counts_off_the_calibrated_range_read_nan(emulator: GloveEmulator) -> None:
    # The emulator's sensors read ~1000 counts straight; this calibration starts at 2000.
    config = SerialGloveConfig(
        port=emulator.device_path, calibration=FlexCalibration.linear(zero_counts=3000.0)
    )
    with SerialGlove(config) as glove:
        assert np.all(np.isnan(glove.read_frame().angles_rad))


@pytest.mark.realtime
def test_the_cli_emulator_serves_a_glove_and_stops_on_sigint() -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "glove", "emulate", "--rate", "500"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        match = re.fullmatch(r"emulating glove on (/dev/pts/\d+)\n", line)
        assert match, line
        with SerialGlove(SerialGloveConfig(port=match.group(1))) as glove:
            frame = glove.read_frame()
            assert frame.healthy and frame.angles_rad.shape == (N_FINGERS,)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=10) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        for stream in (process.stdout, process.stderr):
            if stream is not None:
                stream.close()

"""The serial glove's round trip over a pty: the firmware emulator at 1 kHz, the driver keeping up.

The host reads frames with :class:`~hardware.drivers.serial_glove.SerialGlove`
and sends one COMMAND per ``read_frame()`` (chamber A following a slow 0-100
kPa sine), for ``--duration`` seconds. It prints:

* frames per second received, and frames lost (gaps in the device's sequence
  numbers: frames the firmware made that never arrived);
* the command → frame latency: from writing a COMMAND to receiving the first
  FRAME whose ``ack`` says the firmware had applied it (the frame was sampled
  after the valves were set), p50, p99 and max;
* the machine.

By default the emulator runs as ``pamdash glove emulate`` in its own process,
as the firmware runs on its own microcontroller; ``--in-process`` runs it in a
thread of this process instead (as the tests do), where it shares the GIL
with the host.

Run: ``.venv/bin/python benchmarks/bench_serial.py``. Figures go into
``docs/performance.md`` by hand, with the machine and date.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import re
import signal
import subprocess
import sys
import time
from collections import deque
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from hardware.config import SerialGloveConfig
from hardware.drivers.serial_glove import SerialGlove
from hardware.emulator import GloveEmulator
from hardware.protocol import SEQUENCE_MODULUS
from hardware.safety import SafetySupervisor
from pamcore.parameters import N_FINGERS

ROOT = Path(__file__).resolve().parents[1]
SINE_PERIOD_S = 2.0
SINE_PEAK_KPA = 100.0


@contextlib.contextmanager
def emulator_process(rate_hz: float) -> Iterator[str]:
    """``pamdash glove emulate`` in a child process; yields its device path."""
    process = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "glove", "emulate", "--rate", str(rate_hz)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        match = re.fullmatch(r"emulating glove on (\S+)\n", line)
        if match is None:
            raise RuntimeError(f"the emulator did not start: {line!r}")
        yield match.group(1)
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=10)
        if process.stdout is not None:
            process.stdout.close()


@contextlib.contextmanager
def emulator_thread(rate_hz: float) -> Iterator[str]:
    """The emulator in a thread of this process; yields its device path."""
    with GloveEmulator(rate_hz=rate_hz) as emulator:
        yield emulator.device_path


def acknowledges(ack: int, sequence: int) -> bool:
    """Whether an ack (u16) covers ``sequence`` (u16): it is at or after it, modulo wrap."""
    return (ack - sequence) % SEQUENCE_MODULUS < SEQUENCE_MODULUS // 2


def round_trip(device_path: str, duration_s: float) -> dict[str, float]:
    """Drive the glove for ``duration_s`` s; the figures, in frames, s and ms."""
    latencies_s: list[float] = []
    pending: deque[tuple[int, float]] = deque()  # (sequence, written at perf_counter s)
    reads = 0
    batched = 0
    glove = SerialGlove(SerialGloveConfig(port=device_path))
    glove.connect()
    supervisor = SafetySupervisor(glove)  # the only way to a valve, here as in a session
    try:
        start_s = time.perf_counter()
        received_at_start = glove.frames_received
        while (now_s := time.perf_counter()) - start_s < duration_s:
            before = glove.frames_received
            frame = glove.read_frame()
            reads += 1
            batched += glove.frames_received - before > 1
            ack = glove.acked_sequence
            while pending and ack is not None and acknowledges(ack, pending[0][0]):
                latencies_s.append(frame.timestamp_s - pending.popleft()[1])
            phase = 2.0 * np.pi * (now_s - start_s) / SINE_PERIOD_S
            a_kpa = np.full(N_FINGERS, SINE_PEAK_KPA * 0.5 * (1.0 - np.cos(phase)))
            written_s = time.perf_counter()
            # 0-100 kPa, at most 157 kPa/s: within the caps and the rise limit.
            zeros = np.zeros(N_FINGERS)
            if supervisor.command(a_kpa, zeros, frame.angles_rad, frame.pressures_kpa) is None:
                raise RuntimeError(f"the supervisor vented: {supervisor.fault}")
            assert glove.sent_sequence is not None
            pending.append((glove.sent_sequence, written_s))
        elapsed_s = time.perf_counter() - start_s
        received = glove.frames_received - received_at_start
        lost = glove.frames_lost
    finally:
        glove.disconnect()
    ms = np.asarray(latencies_s) * 1e3
    return {
        "elapsed_s": elapsed_s,
        "frames": received,
        "frames_per_s": received / elapsed_s,
        "frames_lost": lost,
        "reads": reads,
        "batched_reads": batched,
        "latency_p50_ms": float(np.percentile(ms, 50)),
        "latency_p99_ms": float(np.percentile(ms, 99)),
        "latency_max_ms": float(ms.max()),
        "latencies": ms.size,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds (default 10)")
    parser.add_argument("--rate", type=float, default=1000.0, help="frames/s (default 1000)")
    parser.add_argument(
        "--in-process", action="store_true", help="run the emulator in a thread of this process"
    )
    args = parser.parse_args()

    print(
        f"machine: {platform.platform()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )
    where = "a thread of this process" if args.in_process else "its own process"
    print(f"emulator at {args.rate:g} Hz in {where}; {args.duration:g} s, one COMMAND per read")
    emulator = emulator_thread if args.in_process else emulator_process
    with emulator(args.rate) as device_path:
        r = round_trip(device_path, args.duration)
    print(
        f"frames received: {r['frames']:.0f} in {r['elapsed_s']:.2f} s = "
        f"{r['frames_per_s']:.1f} frames/s; lost (sequence gaps): {r['frames_lost']:.0f}"
    )
    print(
        f"reads: {r['reads']:.0f}, of which {r['batched_reads']:.0f} returned the newest of "
        "several frames"
    )
    print(
        f"command -> acknowledging frame latency over {r['latencies']:.0f} commands: "
        f"p50 {r['latency_p50_ms']:.3f} ms, p99 {r['latency_p99_ms']:.3f} ms, "
        f"max {r['latency_max_ms']:.3f} ms"
    )


if __name__ == "__main__":
    main()

"""Issue 3's end-to-end check: `pamdash glove emulate` plus examples/serial_passive_session.py
run a passive session on the serial glove, through the real serial code on a real pty."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

# The emulator is a process of its own whose frames must come within 30 ms: run alone.
pytestmark = [pytest.mark.realtime, pytest.mark.slow, pytest.mark.alone]

ROOT = Path(__file__).resolve().parents[1]


def test_passive_session_on_the_emulated_serial_glove() -> None:
    emulator = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "glove", "emulate", "--rate", "500"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert emulator.stdout is not None
        match = re.fullmatch(r"emulating glove on (/dev/pts/\d+)\n", emulator.stdout.readline())
        assert match
        session = subprocess.run(
            [
                sys.executable,
                "examples/serial_passive_session.py",
                "--port",
                match.group(1),
                "--duration",
                "8",
                "--cycle",
                "4",
                "--peak",
                "0.8",
            ],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=ROOT,
            check=False,
        )
        assert session.returncode == 0, session.stdout + session.stderr
        assert "safety ok" in session.stdout
        errors = [float(x) for x in re.findall(r"mean \|error\| ([0-9.]+) rad", session.stdout)]
        assert len(errors) == 5
        assert max(errors) < 0.15  # it tracked: 0.8 rad peak, errors well below it
    finally:
        emulator.terminate()
        emulator.wait(timeout=10)
        if emulator.stdout is not None:
            emulator.stdout.close()

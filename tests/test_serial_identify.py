"""`pamdash glove identify` on the serial glove: the emulator on a real pty, the real serial
driver, the identification protocol through the safety supervisor; Ctrl-C vents and keeps
the samples recorded until then, in the session samples' columns."""

from __future__ import annotations

import csv
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from backend.reports.exports import SAMPLE_COLUMNS
from pamcore.identification import identification_commands

# The firmware emulator is a process of its own whose frames must come within 30 ms:
# these run alone, after the rest (make test-fast).
pytestmark = pytest.mark.alone

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # over 10 s: outside make test-fast
def test_glove_identify_on_the_emulated_serial_glove_until_ctrl_c(tmp_path: Path) -> None:
    emulator = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "glove", "emulate", "--rate", "500"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    out = tmp_path / "identify.csv"
    try:
        assert emulator.stdout is not None
        match = re.fullmatch(r"emulating glove on (/dev/pts/\d+)\n", emulator.stdout.readline())
        assert match
        run = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "backend.cli",
                "glove",
                "identify",
                "--port",
                match.group(1),
                "--samples",
                str(out),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert run.stdout is not None
        assert "identification protocol on" in run.stdout.readline()  # it runs
        time.sleep(6.0)
        run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=30)
    finally:
        emulator.terminate()
        emulator.wait(timeout=10)
        if emulator.stdout is not None:
            emulator.stdout.close()
    assert run.returncode == 1, stderr
    assert "emergency stop from Ctrl-C" in stderr and "samples recorded" in stderr
    with out.open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == SAMPLE_COLUMNS
    data = np.array([[float(v) if v else np.nan for v in r] for r in rows[1:]])
    col = {name: i for i, name in enumerate(rows[0])}
    t = data[:, col["t_s"]]
    assert 500 < t.shape[0] < 800 and np.all(np.diff(t) > 0)  # about 6 s at 100 Hz
    # What was sent is the protocol (2 s vented, then chamber A ramps to 50 kPa), until the
    # emergency stop vented: the last sample sent nothing.
    schedule = identification_commands()
    sent = data[:-1, col["index_command_a_kpa"]]
    np.testing.assert_allclose(sent, schedule.command_a_kpa[: sent.shape[0], 1], atol=1e-9)
    assert sent.max() == 50.0
    assert data[-1, col["index_command_a_kpa"]] == 0.0
    # and the glove followed: chamber A's pressure rose towards it, the finger bent
    assert np.nanmax(data[:, col["index_pressure_a_kpa"]]) > 40.0
    assert np.nanmax(data[:, col["index_measured_rad"]]) > 0.2

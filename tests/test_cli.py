"""``pamdash bench``: the JSON format, and one-line errors with exit code 2."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from backend.cli import main
from backend.reports.exports import SAMPLE_COLUMNS, sample_csv_header
from pamcore.metrics import oscillation_statistics
from pamcore.parameters import FINGERS

TWIN = Path(__file__).resolve().parents[1] / "examples" / "plants" / "paper-twin.toml"


def pamdash(*args: str) -> subprocess.CompletedProcess[str]:
    """``pamdash args`` through the console script's entry point (:func:`backend.cli.main`)
    in this interpreter, its output captured: a fresh interpreter per call would import
    the whole stack again, 3 s each. ``tests/test_package.py`` runs the installed script."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(["pamdash", *args], code, out.getvalue(), err.getvalue())


def test_tracking_json_has_the_documented_keys() -> None:
    out = pamdash(
        "bench",
        "tracking",
        "--controller",
        "rbfnno",
        "--duration",
        "30",
        "--plant",
        str(TWIN),
        "--seed",
        "3",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert {"controller", "plant", "dt", "duration_s", "wall_s", "fingers"} <= set(data)
    assert data["controller"] == "rbfnno" and data["dt"] == 0.01 and data["duration_s"] == 30
    assert set(data["fingers"]) == {"thumb", "index", "middle", "ring", "little"}
    for stats in data["fingers"].values():
        for window in (stats, stats["initial"], stats["stable"]):
            assert set(window) >= {"max_error_rad", "mean_error_rad", "rmse_rad"}
            assert window["max_error_rad"] >= window["rmse_rad"] >= window["mean_error_rad"] > 0


def test_tracking_samples_csv_is_the_session_export_and_the_json_states_its_windows(
    tmp_path: Path,
) -> None:
    """One analysis serves both: the bench's CSV has the server's columns and formatting,
    and the oscillation measure computed from it is the JSON's."""
    csv_path = tmp_path / "run.csv"
    out = pamdash(
        "bench",
        "tracking",
        "--controller",
        "rbfnno",
        "--trajectory",
        "passive",
        "--duration",
        "60",
        "--samples",
        str(csv_path),
        "--json",
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["windows"]["initial_s"] == [0.0, 20.0]
    assert data["windows"]["stable_s"] == [0.0, 60.0]  # shorter than 10 cycles: all of it
    lines = csv_path.read_text(encoding="utf-8").splitlines()
    assert lines[0] + "\n" == sample_csv_header() and lines[0].split(",") == list(SAMPLE_COLUMNS)
    assert len(lines) == 1 + 6000  # every step
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    col = {name: i for i, name in enumerate(SAMPLE_COLUMNS)}
    np.testing.assert_allclose(table[:3, 0], [0.0, 0.01, 0.02])
    error = np.column_stack(
        [table[:, col[f"{f}_desired_rad"]] - table[:, col[f"{f}_measured_rad"]] for f in FINGERS]
    )
    command = np.column_stack([table[:, col[f"{f}_command_a_kpa"]] for f in FINGERS])
    from_csv = oscillation_statistics(0.01, error, command)
    for name, ours in zip(FINGERS, from_csv, strict=True):
        osc = data["fingers"][name]["oscillation"]
        assert set(osc) == {"hf_rms_rad", "hf_command_rms_kpa", "dominant_hz"}
        # the CSV holds the stored resolution (0.001 rad, 0.1 kPa): equal to within it
        np.testing.assert_allclose(osc["hf_rms_rad"], ours.hf_rms_rad, atol=1e-3)
        np.testing.assert_allclose(osc["hf_command_rms_kpa"], ours.hf_command_rms_kpa, atol=0.1)
    # the re-identified twin: no limit cycle with the paper's RBFNNO (issue 11's bound)
    index = data["fingers"]["index"]["oscillation"]
    assert 0.0 < index["hf_rms_rad"] <= 0.03 and index["dominant_hz"] >= 1.0


def test_tracking_stable_window_of_a_long_passive_run_is_its_last_10_cycles() -> None:
    out = pamdash(
        "bench",
        "tracking",
        "--controller",
        "pid",
        "--trajectory",
        "passive",
        "--duration",
        "300",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["windows"]["stable_s"] == [50.0, 300.0]


def test_samples_file_that_cannot_be_written_is_one_line(tmp_path: Path) -> None:
    target = tmp_path / "missing" / "run.csv"
    out = pamdash(
        "bench", "tracking", "--controller", "pid", "--duration", "3", "--samples", str(target)
    )
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.strip().startswith(f"pamdash: error: cannot write {target}")
    assert len(out.stderr.strip().splitlines()) == 1
    assert not target.parent.exists()


@pytest.mark.slow
def test_tracking_one_finger_as_text() -> None:
    out = pamdash(
        "bench",
        "tracking",
        "--controller",
        "pid",
        "--finger",
        "ring",
        "--trajectory",
        "passive",
        "--duration",
        "5",
    )
    assert out.returncode == 0, out.stderr
    assert "ring" in out.stdout and "thumb" not in out.stdout


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--controller", "lqr"], "--controller"),
        (["--controller", "rbfnno", "--finger", "toe"], "--finger"),
        (["--controller", "rbfnno", "--dt", "0"], "--dt"),
        (["--controller", "rbfnno", "--dt", "nan"], "--dt"),
        (["--controller", "rbfnno", "--duration", "-5"], "--duration"),
        (["--controller", "rbfnno", "--nodes", "0"], "--nodes"),
        (["--controller", "rbfnno", "--plant", "/nonexistent.toml"], "cannot read"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: list[str], says: str) -> None:
    out = pamdash("bench", "tracking", *args)
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], out.stderr
    assert "Traceback" not in out.stderr


def test_bad_plant_field_is_named(tmp_path: Path) -> None:
    text = TWIN.read_text(encoding="utf-8").replace("substeps = 4", "substeps = 4\nsubstepz = 2")
    bad = tmp_path / "bad.toml"
    bad.write_text(text, encoding="utf-8")
    out = pamdash("bench", "tracking", "--controller", "rbfnno", "--plant", str(bad))
    assert out.returncode == 2
    assert out.stderr.strip() == (
        "pamdash: error: rig.substepz: unknown field; allowed: substeps, timing_jitter_s"
    )

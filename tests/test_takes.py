"""Recorded takes of the healthy hand: real C3D files written with ezc3d, and CSV tables."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.takes import (
    Take,
    TakeError,
    check_c3d,
    read_angle_csv,
    read_c3d,
    read_marker_csv,
    write_angle_csv,
)
from pamcore.mirror import PAPER_MARKERS, MarkerSet
from pamcore.parameters import FINGERS
from tests.mirror_helpers import grasp_take_points, write_c3d

RATE = 200.0
ONE_DEGREE = np.radians(1.0)


@pytest.fixture(scope="module")
def grasp() -> tuple[np.ndarray, np.ndarray]:
    """Five seconds of grasping at 200 Hz: markers (mm) and the true angles."""
    return grasp_take_points(5.0, RATE)


@pytest.fixture(scope="module")
def grasp_file(
    tmp_path_factory: pytest.TempPathFactory, grasp: tuple[np.ndarray, np.ndarray]
) -> Path:
    return write_c3d(tmp_path_factory.mktemp("c3d") / "grasp.c3d", grasp[0], RATE)


def one_sentence(err: pytest.ExceptionInfo[TakeError]) -> str:
    msg = str(err.value)
    assert "\n" not in msg and msg.endswith("."), msg
    return msg


# -- C3D ---------------------------------------------------------------------------


def test_a_c3d_take_gives_the_true_angles(
    grasp_file: Path, grasp: tuple[np.ndarray, np.ndarray]
) -> None:
    take = read_c3d(grasp_file)
    truth = grasp[1]
    assert take.angles_rad.shape == (1000, 5) and take.rate_hz == RATE
    np.testing.assert_allclose(take.t_s, np.arange(1000) / RATE)
    assert np.max(np.abs(take.angles_rad - truth)) < 1e-4  # float32 in the file
    assert take.bad == [] and take.source == "grasp.c3d"
    assert "marker units: mm" in take.notes
    assert not take.angles_rad.flags.writeable
    same = read_c3d(grasp_file.read_bytes(), name="upload.c3d")
    np.testing.assert_array_equal(same.angles_rad, take.angles_rad)
    assert same.source == "upload.c3d"


def test_marker_noise_stays_within_a_degree(tmp_path: Path) -> None:
    points, truth = grasp_take_points(5.0, RATE, noise_mm=0.1, seed=7)
    take = read_c3d(write_c3d(tmp_path / "noisy.c3d", points, RATE))
    rms = np.sqrt(np.mean((take.angles_rad - truth) ** 2, axis=0))
    assert np.all(rms < ONE_DEGREE), np.degrees(rms)
    assert set(take.marker_noise_mm) == set(PAPER_MARKERS.names)
    assert all(0.08 < v < 0.12 for v in take.marker_noise_mm.values()), take.marker_noise_mm
    assert take.bad == []  # below the warning level


@pytest.mark.parametrize(("units", "scale"), [("mm", 1.0), ("m", 1e-3)])
def test_noisy_markers_are_estimated_and_flagged_with_the_angle_error_they_imply(
    tmp_path: Path, units: str, scale: float
) -> None:
    """1 mm of marker noise puts 3-5° of noise into the angles (and lifts the open hand):
    the import says so, per marker in mm (whatever the file's units) and per finger in
    degrees, and smooths the markers first, so the angles come out within 2° RMS."""
    points, truth = grasp_take_points(5.0, 100.0, noise_mm=1.0, seed=3)
    take = read_c3d(write_c3d(tmp_path / "noisy.c3d", points * scale, 100.0, units=units))
    assert all(0.85 < v < 1.15 for v in take.marker_noise_mm.values()), take.marker_noise_mm
    estimate = np.degrees([take.angle_noise_rad[f] for f in FINGERS])
    assert np.all((estimate > 2.5) & (estimate < 6.0)), estimate
    error = np.degrees(np.sqrt(np.nanmean((take.angles_rad - truth) ** 2, axis=0)))
    assert np.all(error < 2.0), error
    for pct in (1.0, 99.0):  # the open hand and the grasp where they truly are
        off = np.percentile(take.angles_rad, pct, axis=0) - np.percentile(truth, pct, axis=0)
        assert np.all(np.abs(np.degrees(off)) < 2.0), (pct, np.degrees(off))
    (warning,) = [b for b in take.bad if "marker noise" in b]
    assert "above 0.5 mm RMS on 16 of 16 markers" in warning
    assert "the markers were smoothed at 6 Hz" in warning
    worst = max(take.angle_noise_rad, key=lambda f: take.angle_noise_rad[f])
    assert f"{np.degrees(take.angle_noise_rad[worst]):.1f}° RMS ({worst})" in warning


def test_occlusions_short_filled_long_flagged(
    tmp_path: Path, grasp: tuple[np.ndarray, np.ndarray]
) -> None:
    points, truth = grasp[0].copy(), grasp[1]
    n = points.shape[0]
    residuals = np.zeros((n, 16))
    pip = PAPER_MARKERS.names.index("INDEX_PIP")
    residuals[100:111, pip] = -1.0  # 11 frames, 0.055 s: filled
    residuals[300:401, pip] = -1.0  # 101 frames, 0.505 s: left as a gap
    points[500:520, PAPER_MARKERS.names.index("RING_DIP")] = np.nan  # 0.100 s: filled
    points[990:, 0] = np.nan  # the wrist, at the end: never extrapolated
    take = read_c3d(write_c3d(tmp_path / "occluded.c3d", points, RATE, residuals=residuals))
    a = take.angles_rad
    assert np.max(np.abs(a[100:111, 1] - truth[100:111, 1])) < ONE_DEGREE
    assert np.max(np.abs(a[500:520, 3] - truth[500:520, 3])) < ONE_DEGREE
    assert np.all(np.isnan(a[300:401, 1])) and np.all(np.isfinite(a[300:401, [0, 2, 3, 4]]))
    assert np.all(np.isnan(a[990:]))
    assert take.bad == [
        "all fingers: WRIST occluded at frames 990-999 (4.950-4.995 s, 0.050 s), "
        "at the edge of the take, left as gap",
        "index: INDEX_PIP occluded at frames 300-400 (1.500-2.000 s, 0.505 s), left as gap",
    ]
    assert "filled 2 gaps" in take.notes[0]
    assert "INDEX_PIP (index PIP): gap at frames 100-110 (0.500-0.550 s, 0.055 s) filled" in (
        take.notes
    )
    assert "RING_DIP (ring DIP): gap at frames 500-519 (2.500-2.595 s, 0.100 s) filled" in (
        take.notes
    )


def test_a_qualisys_take_with_spaces_in_parameter_names_is_read(tmp_path: Path) -> None:
    """QTM names parameters with spaces ("Uncropped Measurement Length") and may write
    metres at another frame rate: read as ezc3d reads it, angles as true as ever."""
    import ezc3d  # type: ignore[import-untyped]  # noqa: PLC0415

    points, truth = grasp_take_points(2.0, 150.0)
    path = write_c3d(tmp_path / "qtm.c3d", points / 1000.0, 150.0, units="m")
    c3d = ezc3d.c3d(str(path))
    c3d.add_parameter("TRIAL", "Uncropped Measurement Length", [300])
    c3d.add_parameter("QTM INFO", "Software Version", ["2023.1"])
    c3d.write(str(path))
    take = read_c3d(path)
    assert take.rate_hz == 150.0 and take.angles_rad.shape == (300, 5)
    assert np.max(np.abs(take.angles_rad - truth)) < 1e-3
    assert "marker units: m" in take.notes


def test_vicon_subject_prefixes_and_lab_marker_names(
    tmp_path: Path, grasp: tuple[np.ndarray, np.ndarray]
) -> None:
    labels = [f"Anna:{m}" for m in PAPER_MARKERS.names]
    take = read_c3d(write_c3d(tmp_path / "vicon.c3d", grasp[0], RATE, labels=labels))
    assert np.max(np.abs(take.angles_rad - grasp[1])) < 1e-4
    lab = MarkerSet.from_mapping(
        {"wrist": "RWRA", "fingers": {f: [f"R{f}1", f"R{f}2", f"R{f}3"] for f in FINGERS}}
    )
    path = write_c3d(tmp_path / "lab.c3d", grasp[0], RATE, labels=list(lab.names), units=None)
    take = read_c3d(path, lab)
    assert np.max(np.abs(take.angles_rad - grasp[1])) < 1e-4
    assert "marker units: not given (POINT:UNITS missing)" in take.notes


def test_missing_and_wrong_marker_names(
    tmp_path: Path, grasp: tuple[np.ndarray, np.ndarray]
) -> None:
    keep = [k for k, m in enumerate(PAPER_MARKERS.names) if m not in ("RING_PIP", "LITTLE_DIP")]
    path = write_c3d(
        tmp_path / "missing.c3d",
        grasp[0][:, keep],
        RATE,
        labels=[PAPER_MARKERS.names[k] for k in keep],
    )
    with pytest.raises(TakeError) as err:
        read_c3d(path)
    assert one_sentence(err).startswith(
        "missing.c3d lacks marker(s) RING_PIP, LITTLE_DIP (it has WRIST, THUMB_MCP,"
    )
    lower = [m.lower() for m in PAPER_MARKERS.names]
    path = write_c3d(tmp_path / "lower.c3d", grasp[0], RATE, labels=lower)
    with pytest.raises(TakeError) as err:
        read_c3d(path)
    assert "lacks marker(s) WRIST, THUMB_MCP" in one_sentence(err)
    assert "(it has wrist, thumb_mcp, thumb_pip" in str(err.value)
    twice = list(PAPER_MARKERS.names)
    twice[5] = "INDEX_MCP"
    with pytest.raises(TakeError) as err:
        read_c3d(write_c3d(tmp_path / "twice.c3d", grasp[0], RATE, labels=twice))
    assert "has marker 'INDEX_MCP' twice (points 5 and 6)" in one_sentence(err)


def test_a_frame_rate_of_zero_is_refused(
    tmp_path: Path, grasp: tuple[np.ndarray, np.ndarray]
) -> None:
    # ezc3d refuses to write a rate of 0 (it aborts), so write 123.25 Hz and patch it out.
    data = write_c3d(tmp_path / "r.c3d", grasp[0][:50], 123.25).read_bytes()
    marker = struct.pack("<f", 123.25)
    assert data.count(marker) == 3  # the header, POINT:RATE and ROTATION:RATE
    zero = data.replace(marker, bytes(4))
    with pytest.raises(TakeError) as err:
        read_c3d(zero, name="rate0.c3d")
    assert one_sentence(err) == "rate0.c3d has no usable frame rate: the header gives 0 Hz."
    only_param = zero[:20] + marker + zero[24:]  # the header's rate back
    with pytest.raises(TakeError, match=r"POINT:RATE gives 0 Hz\.$"):
        read_c3d(only_param, name="rate0.c3d")


def test_corrupt_truncated_empty_and_oversized_files(grasp_file: Path, tmp_path: Path) -> None:
    good = grasp_file.read_bytes()
    data_start = (struct.unpack_from("<H", good, 16)[0] - 1) * 512  # header word 9
    frame_bytes = 16 * 4 * 4  # 16 markers, x y z residual, float32
    rng = np.random.default_rng(0)
    cases: list[tuple[bytes, str]] = [
        (b"", "x.c3d is empty (0 bytes)."),
        (good[:300], "x.c3d is 300 bytes long, shorter than a C3D header (512 bytes)."),
        (
            b"time_s,WRIST_x\n" * 60,
            "x.c3d is not a C3D file: byte 1 is 0x69, where a C3D file has 0x50.",
        ),
        (good[:700], "x.c3d is truncated inside its parameter section (700 bytes)."),
        (
            good[: data_start + 500 * frame_bytes + 100],
            "x.c3d is truncated: it holds 500 of its 1000 frames (data ends in frame 501).",
        ),
        (
            good[:516] + bytes(508) + good[1024:],
            "x.c3d has no POINT:USED parameter (the number of markers).",
        ),
    ]
    for data, says in cases:
        with pytest.raises(TakeError) as err:
            read_c3d(data, name="x.c3d")
        assert one_sentence(err) == says
    garbage = bytearray(good)
    garbage[520:900] = rng.integers(0, 256, 380, dtype=np.uint8).tobytes()
    with pytest.raises(TakeError, match=r"^x\.c3d: the parameter section is corrupt at byte \d+"):
        read_c3d(bytes(garbage), name="x.c3d")
    with pytest.raises(TakeError) as err:
        read_c3d(grasp_file, max_bytes=100_000)
    assert one_sentence(err) == "grasp.c3d is 0.3 MB; the limit is 0.1 MB."
    with pytest.raises(TakeError) as err:
        read_c3d(tmp_path / "nowhere.c3d")
    assert one_sentence(err) == "nowhere.c3d cannot be read: No such file or directory."


def test_values_that_hang_or_crash_ezc3d_are_refused_first(grasp_file: Path) -> None:
    """Found by fuzzing ezc3d 1.7.2 in subprocesses: each of these hung or crashed it."""
    good = grasp_file.read_bytes()
    layout = check_c3d(good)
    assert layout.n_frames == 1000 and layout.labels == PAPER_MARKERS.names
    ratio = _param_offset(good, b"RATIO")
    bad = bytearray(good)
    bad[ratio + 1] = 0xF3  # ROTATION:RATIO = -3328
    with pytest.raises(TakeError) as err:
        read_c3d(bytes(bad), name="x.c3d")
    assert "ROTATION:RATIO" in one_sentence(err)


@settings(max_examples=300, deadline=None)
@given(
    edits=st.lists(st.tuples(st.integers(0, 2047), st.integers(0, 255)), min_size=1, max_size=12),
    cut=st.one_of(st.none(), st.integers(0, 300_000)),
)
def test_any_corruption_is_a_take_error_or_a_valid_layout(
    grasp_c3d_bytes: bytes, edits: list[tuple[int, int]], cut: int | None
) -> None:
    data = bytearray(grasp_c3d_bytes)
    for at, value in edits:
        data[at] = value
    try:
        layout = check_c3d(bytes(data[:cut]))
    except TakeError as err:
        assert "\n" not in str(err)
    else:
        assert layout.n_points >= 1 and layout.n_frames >= 1 and layout.rate_hz > 0


@pytest.fixture(scope="module")
def grasp_c3d_bytes(grasp_file: Path) -> bytes:
    return grasp_file.read_bytes()


def _param_offset(data: bytes, name: bytes) -> int:
    """Offset of the first data byte of the (scalar, numeric) parameter ``name``."""
    at = data.index(name, 512)
    return at + len(name) + 2 + 2  # offset word, type, 0 dimensions


# -- CSV ---------------------------------------------------------------------------


def marker_csv(
    points: np.ndarray, rate: float, names: tuple[str, ...] = PAPER_MARKERS.names
) -> str:
    head = ",".join(["time_s"] + [f"{m}_{a}" for m in names for a in "xyz"])
    rows = [
        ",".join([f"{k / rate:.4f}"] + ["" if np.isnan(v) else f"{v:.4f}" for v in p.ravel()])
        for k, p in enumerate(points)
    ]
    return "\n".join(["# exported by a test", head, *rows]) + "\n"


def test_a_marker_csv_gives_the_true_angles(grasp: tuple[np.ndarray, np.ndarray]) -> None:
    points, truth = grasp[0][:400].copy(), grasp[1][:400]
    points[50:60, PAPER_MARKERS.names.index("MIDDLE_PIP"), 2] = np.nan  # an empty cell: filled
    points[200:300, PAPER_MARKERS.names.index("THUMB_DIP")] = np.nan  # 0.5 s: flagged
    take = read_marker_csv(marker_csv(points, RATE).encode(), name="take.csv")
    assert take.rate_hz == pytest.approx(RATE)
    ok = np.isfinite(take.angles_rad)
    assert np.max(np.abs(take.angles_rad[ok] - truth[ok])) < ONE_DEGREE / 10
    assert take.bad == [
        "thumb: THUMB_DIP occluded at frames 200-299 (1.000-1.495 s, 0.500 s), left as gap"
    ]
    frames = marker_csv(points, RATE).replace("time_s", "frame")
    frames = "\n".join(
        [frames.splitlines()[1]]
        + [f"{k + 1}," + ln.split(",", 1)[1] for k, ln in enumerate(frames.splitlines()[2:])]
    )
    by_frame = read_marker_csv(frames.encode(), rate_hz=RATE)
    np.testing.assert_allclose(by_frame.angles_rad, take.angles_rad, equal_nan=True)


@pytest.mark.parametrize(
    ("edit", "rate", "says"),
    [
        (
            lambda s: s.replace("INDEX_PIP_", "INDEX_MID_"),
            None,
            "take.csv lacks marker(s) INDEX_PIP (its columns: WRIST_x, WRIST_y,",
        ),
        (
            lambda s: s.replace("RING_DIP_z", "RING_DIP_w"),
            None,
            "take.csv lacks column(s) RING_DIP_z (its columns:",
        ),
        (
            lambda s: s.replace("time_s", "Time"),
            None,
            "take.csv: the first column must be time_s or frame, not 'Time'.",
        ),
        (
            lambda s: s.replace("time_s", "frame"),
            None,
            "take.csv: a frame column needs the frame rate (rate_hz).",
        ),
        (lambda s: s, 0.0, "take.csv: the frame rate must be above 0 Hz, got 0 Hz."),
        (lambda s: s, 100.0, "take.csv: time_s gives 200 Hz, not the 100 Hz given."),
        (
            lambda s: s.replace("\n0.0150,", "\n0.0175,"),
            None,
            "take.csv: time_s is irregular at line 6: a step of 0.0075 s, the median is 0.005 s.",
        ),
        (
            lambda s: s.replace("\n0.0150,", "\n0.0050,"),
            None,
            "take.csv: time_s at line 6 (0.005) does not increase from line 5 (0.01).",
        ),
        (lambda s: s.replace("\n0.0150,", "\n,"), None, "take.csv: line 6 has no time_s."),
        (
            lambda s: _cell(s, 6, 8, "12,5"),
            None,
            "take.csv: line 6 has 50 cells where the header has 49.",
        ),
        (
            lambda s: _cell(s, 6, 8, "n/a"),
            None,
            "take.csv: line 6, column 8 (THUMB_PIP_x): 'n/a' is not a number.",
        ),
        (
            lambda s: _cell(s, 7, 2, "inf"),
            None,
            "take.csv: line 7, column 2 (WRIST_x) is infinite.",
        ),
        (
            lambda s: s.replace("WRIST_y", "WRIST_x"),
            None,
            "take.csv: column 'WRIST_x' appears twice (columns 2 and 3).",
        ),
        (
            lambda s: "\n".join(s.splitlines()[:3]),
            None,
            "take.csv has 1 data rows; a take needs at least 2.",
        ),
        (lambda s: "", None, "take.csv is empty: no header line."),
    ],
)
def test_bad_marker_csvs_name_the_line_column_or_marker(
    grasp: tuple[np.ndarray, np.ndarray], edit: object, rate: float | None, says: str
) -> None:
    text = edit(marker_csv(grasp[0][:20], RATE))  # type: ignore[operator]
    with pytest.raises(TakeError) as err:
        read_marker_csv(text.encode(), rate_hz=rate, name="take.csv")
    assert one_sentence(err).startswith(says)


def _cell(text: str, line: int, column: int, value: str) -> str:
    """``text`` with the cell at 1-based ``line`` and ``column`` replaced."""
    lines = text.splitlines()
    cells = lines[line - 1].split(",")
    cells[column - 1] = value
    lines[line - 1] = ",".join(cells)
    return "\n".join(lines)


def test_angle_csv_round_trip_and_gaps(tmp_path: Path) -> None:
    t = np.arange(300) / 100.0
    angles = 0.6 * (1 - np.cos(t))[:, None] * np.linspace(0.7, 1.1, 5)
    angles[40:45, 1] = np.nan  # 0.05 s: filled
    angles[100:150, 4] = np.nan  # 0.5 s: flagged
    take = Take(t, angles, 100.0, [], "glove")
    path = tmp_path / "take.csv"
    path.write_text(write_angle_csv(take))
    back = read_angle_csv(path)
    assert back.rate_hz == pytest.approx(100.0)
    np.testing.assert_allclose(back.angles_rad[100:150], angles[100:150], atol=1e-6, equal_nan=True)
    assert abs(back.angles_rad[42, 1] - 0.6 * (1 - np.cos(0.42)) * 0.8) < 1e-3
    assert back.bad == ["little: frames 100-149 missing (1.000-1.490 s, 0.500 s), left as gap"]
    with pytest.raises(TakeError) as err:
        read_angle_csv(b"time_s,thumb_rad,index_rad\n0,1,2\n0.01,1,2\n", name="a.csv")
    assert one_sentence(err) == (
        "a.csv lacks column(s) middle_rad, ring_rad, little_rad (it has thumb_rad, index_rad)."
    )

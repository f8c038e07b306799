"""Mirror mode's numerics: bending angles, gap filling, smoothing and the range mapping."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pamcore.exceptions import ParameterError
from pamcore.mirror import (
    PAPER_MARKERS,
    Gap,
    LowPassFilter,
    MarkerSet,
    MirrorMapping,
    OneEuroFilter,
    bending_angles,
    bending_angles_from_points,
    contralateral,
    fill_gaps,
    fill_marker_gaps,
    healthy_range,
    reflect_markers,
)
from pamcore.parameters import FINGERS, N_FINGERS, table2_arrays
from tests.mirror_helpers import SEGMENTS_M, finger_points, rotation, to_lab

angle = st.floats(0.0, 3.0)
unit_vector = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(
    lambda v: math.sqrt(sum(c * c for c in v)) > 0.1
)


def as_dict(points: np.ndarray) -> dict[str, np.ndarray]:
    return {name: points[:, k, :] for k, name in enumerate(PAPER_MARKERS.names)}


# -- bending angles --------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    mcp=st.lists(angle, min_size=5, max_size=5),
    pip=st.lists(angle, min_size=5, max_size=5),
    lengths=st.lists(st.floats(0.005, 0.1), min_size=15, max_size=15),
    axes=st.lists(unit_vector, min_size=10, max_size=10),
    hand_axis=unit_vector,
    hand_angle=st.floats(-math.pi, math.pi),
    shift=st.tuples(*[st.floats(-2.0, 2.0)] * 3),
    millimetres=st.booleans(),
)
def test_bending_angle_is_mcp_plus_pip_whatever_the_pose(
    mcp: list[float],
    pip: list[float],
    lengths: list[float],
    axes: list[tuple[float, float, float]],
    hand_axis: tuple[float, float, float],
    hand_angle: float,
    shift: tuple[float, float, float],
    millimetres: bool,
) -> None:
    bend_axes = np.array(axes).reshape(5, 2, 3)
    try:
        hand = finger_points(
            np.array([mcp]), np.array([pip]), np.reshape(lengths, (5, 3)), bend_axes
        )
    except ValueError:  # an axis along its segment names no joint axis
        assume(False)
    scale = 1000.0 if millimetres else 1.0
    lab = to_lab(hand, rotation(np.array(hand_axis), hand_angle), np.array(shift) * scale, scale)
    got = bending_angles(as_dict(lab), PAPER_MARKERS)
    np.testing.assert_allclose(got[0], np.add(mcp, pip), atol=1e-6)
    mirrored = reflect_markers(as_dict(lab), normal=hand_axis)
    np.testing.assert_allclose(bending_angles(mirrored, PAPER_MARKERS), got, atol=1e-9)


def test_a_straight_hand_in_line_with_the_wrist_reads_zero_and_flexion_is_positive() -> None:
    flat = np.zeros((1, 5))
    hand = finger_points(flat, flat)
    np.testing.assert_allclose(bending_angles_from_points(hand), flat, atol=1e-12)
    bent = bending_angles_from_points(finger_points(flat + 0.5, flat + 0.25))
    np.testing.assert_allclose(bent, 0.75, atol=1e-12)


def test_a_mirrored_right_hand_is_a_left_hand_with_the_same_angles() -> None:
    mcp = np.array([[0.2, 0.8, 0.9, 1.0, 1.1]])
    right = as_dict(finger_points(mcp, mcp * 0.5))
    left = reflect_markers(right, normal=(0.0, 1.0, 0.0))  # across the sagittal plane
    assert left["INDEX_MCP"][0, 1] == pytest.approx(-right["INDEX_MCP"][0, 1])
    np.testing.assert_allclose(
        bending_angles(left, PAPER_MARKERS), bending_angles(right, PAPER_MARKERS), atol=1e-12
    )


def test_a_missing_or_coincident_marker_gives_nan_for_its_fingers_only() -> None:
    pts = finger_points(np.full((3, 5), 0.4), np.full((3, 5), 0.3))
    pts[0, PAPER_MARKERS.names.index("INDEX_PIP")] = np.nan
    pts[1, 0] = np.nan  # the wrist: every finger
    pts[2, PAPER_MARKERS.names.index("RING_DIP")] = pts[2, PAPER_MARKERS.names.index("RING_PIP")]
    got = bending_angles_from_points(pts)
    assert np.isnan(got[0, 1]) and np.all(np.isfinite(np.delete(got[0], 1)))
    assert np.all(np.isnan(got[1]))
    assert np.isnan(got[2, 3]) and np.all(np.isfinite(np.delete(got[2], 3)))


def test_markers_are_checked_by_name() -> None:
    markers = as_dict(finger_points(np.zeros((2, 5)), np.zeros((2, 5))))
    del markers["LITTLE_DIP"], markers["RING_PIP"]
    with pytest.raises(ParameterError, match=r"markers\.RING_PIP: missing \(also missing: LITTLE"):
        bending_angles(markers, PAPER_MARKERS)
    markers = as_dict(finger_points(np.zeros((2, 5)), np.zeros((2, 5))))
    markers["THUMB_DIP"] = np.zeros((3, 3))
    with pytest.raises(ParameterError, match=r"markers\.THUMB_DIP: must be \(2, 3\)"):
        bending_angles(markers, PAPER_MARKERS)


# -- marker sets -----------------------------------------------------------------------


def test_the_paper_marker_set_has_a_wrist_and_three_per_finger() -> None:
    names = PAPER_MARKERS.names
    assert len(names) == 16 and len(set(names)) == 16
    assert names[:4] == ("WRIST", "THUMB_MCP", "THUMB_PIP", "THUMB_DIP")
    assert names[-1] == "LITTLE_DIP"
    assert PAPER_MARKERS.role("RING_PIP") == "ring PIP"
    assert PAPER_MARKERS.fingers_using("WRIST") == FINGERS
    assert PAPER_MARKERS.fingers_using("INDEX_DIP") == ("index",)


def test_a_lab_marker_set_loads_from_toml(tmp_path: Path) -> None:
    path = tmp_path / "lab.toml"
    rows = "\n".join(
        f'{f} = ["R{f[:2].upper()}1", "R{f[:2].upper()}2", "R{f[:2].upper()}3"]' for f in FINGERS
    )
    path.write_text(f'wrist = "RWRA"\n[fingers]\n{rows}\n')
    ms = MarkerSet.load(path)
    assert ms.wrist == "RWRA" and ms.fingers["index"] == ("RIN1", "RIN2", "RIN3")
    assert MarkerSet.from_mapping(ms.model_dump()) == ms


GOOD_FINGERS = {f: [f + "1", f + "2", f + "3"] for f in FINGERS}


@pytest.mark.parametrize(
    ("data", "says"),
    [
        ({"wrist": "W"}, "marker_set.fingers: missing field"),
        ({"wrist": "W", "fingers": {"index": ["a", "b", "c"]}}, "missing finger(s): thumb,"),
        (
            {"wrist": "W", "fingers": {f: [f + "1", f + "2"] for f in FINGERS}},
            "marker_set.fingers.thumb: must be three marker names (MCP, PIP, DIP)",
        ),
        (
            {"wrist": "W", "fingers": {f: [f + "1", f + "2", "W"] for f in FINGERS}},
            "thumb DIP: marker 'W' is also wrist",
        ),
        (
            {
                "wrist": "W",
                "fingers": {
                    **{f: [f + "1", f + "2", f + "3"] for f in FINGERS},
                    "pinky": ["x", "y", "z"],
                },
            },
            "marker_set.fingers.pinky: unknown finger; allowed: thumb, index",
        ),
        (
            {"wrist": "W", "hand": "left", "fingers": GOOD_FINGERS},
            "marker_set.hand: unknown field; allowed: wrist, fingers",
        ),
        ({"wrist": " W", "fingers": GOOD_FINGERS}, "padded with spaces"),
    ],
)
def test_bad_marker_sets_are_one_line_naming_the_field(data: dict[str, object], says: str) -> None:
    with pytest.raises(ParameterError) as err:
        MarkerSet.from_mapping(data)
    assert says in str(err.value)
    assert "\n" not in str(err.value)


def test_contralateral_pairs_fingers_anatomically() -> None:
    a = np.arange(5.0)
    out = contralateral(a, "left")
    np.testing.assert_array_equal(out, a)
    assert out is not a
    with pytest.raises(ParameterError, match="healthy_side"):
        contralateral(a, "up")  # type: ignore[arg-type]


# -- gaps ------------------------------------------------------------------------------


def test_short_gaps_are_filled_and_long_ones_flagged() -> None:
    rate = 200.0
    t = np.arange(1000) / rate
    truth = np.column_stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * 0.7 * t), t])
    x = truth.copy()
    x[100:120] = np.nan  # 20 frames = 0.100 s: filled
    x[300:321, 1] = np.nan  # 21 frames = 0.105 s, one coordinate: the frame is missing
    x[0:5] = np.nan  # at the start: never extrapolated
    x[995:] = np.nan
    filled, gaps = fill_gaps(x, rate, max_gap_s=0.1)
    np.testing.assert_allclose(filled[100:120], truth[100:120], atol=5e-4)  # (ωh)⁴/384
    assert gaps == [Gap(0, 4), Gap(300, 320), Gap(995, 999)]
    assert np.all(np.isnan(filled[300:321])) and np.all(np.isnan(filled[:5]))
    assert gaps[1].duration_s(rate) == pytest.approx(0.105)
    linear, _ = fill_gaps(x[:, 0], rate, method="linear")
    np.testing.assert_allclose(linear[100:120], truth[100:120, 0], atol=0.02)


@settings(max_examples=40, deadline=None)
@given(
    gaps=st.lists(st.tuples(st.integers(1, 380), st.integers(1, 40)), min_size=1, max_size=5),
    freq=st.floats(0.2, 1.5),
)
def test_gap_filling_property(gaps: list[tuple[int, int]], freq: float) -> None:
    rate, n = 200.0, 400
    t = np.arange(n) / rate
    truth = 30.0 * np.sin(2 * np.pi * freq * t + 0.3)  # mm, a smooth finger motion
    x = truth.copy()
    for start, length in gaps:
        x[start : min(start + length, n - 1)] = np.nan
    filled, left = fill_gaps(x, rate, max_gap_s=0.1)
    for g in _runs(np.isnan(x)):
        if g.frames <= 20:
            assert g not in left
            span = slice(g.start_frame, g.end_frame + 1)
            np.testing.assert_allclose(filled[span], truth[span], atol=0.1)
        else:
            assert g in left
            assert np.all(np.isnan(filled[g.start_frame : g.end_frame + 1]))
    np.testing.assert_array_equal(filled[~np.isnan(x)], x[~np.isnan(x)])


def _runs(mask: np.ndarray) -> list[Gap]:
    out: list[Gap] = []
    k = 0
    while k < mask.size:
        if mask[k]:
            j = k
            while j + 1 < mask.size and mask[j + 1]:
                j += 1
            out.append(Gap(k, j))
            k = j + 1
        else:
            k += 1
    return out


def test_the_gap_report_names_finger_marker_and_frames() -> None:
    pts = finger_points(np.full((400, 5), 0.5), np.full((400, 5), 0.4))
    markers = as_dict(pts)
    markers["INDEX_PIP"] = markers["INDEX_PIP"].copy()
    markers["INDEX_PIP"][120:181] = np.nan  # 61 frames, 0.305 s
    markers["WRIST"] = markers["WRIST"].copy()
    markers["WRIST"][10:15] = np.nan  # filled
    markers["RING_DIP"] = np.full((400, 3), np.nan)
    filled, report = fill_marker_gaps(markers, PAPER_MARKERS, 200.0)
    assert report.problems() == [
        "index: INDEX_PIP occluded at frames 120-180 (0.600-0.900 s, 0.305 s), left as gap",
        "ring: RING_DIP never seen (all 400 frames), left as gap",
    ]
    assert report.filled["WRIST"] == [Gap(10, 14)]
    assert "filled 1 gap" in report.summary()
    angles = bending_angles(filled, PAPER_MARKERS)
    assert np.all(np.isnan(angles[120:181, 1])) and np.all(np.isfinite(angles[:, [0, 2, 4]]))


# -- filters ---------------------------------------------------------------------------


def _run(filt: LowPassFilter | OneEuroFilter, x: np.ndarray, dt: float) -> np.ndarray:
    return np.array([filt.step(np.full(N_FINGERS, v), dt)[0] for v in x])


def test_low_pass_step_response_and_delay_on_a_ramp() -> None:
    lp = LowPassFilter(cutoff_hz=2.0)
    tau = lp.delay_s
    assert tau == pytest.approx(1.0 / (2 * math.pi * 2.0))
    dt = 0.001
    step = _run(lp, np.r_[0.0, np.ones(2000)], dt)
    k = round(tau / dt)
    assert step[k] == pytest.approx(1.0 - math.exp(-1.0), abs=0.01)
    assert step[-1] == pytest.approx(1.0, abs=1e-6)
    lp.reset()
    t = np.arange(0.0, 3.0, 0.01)
    ramp = 0.2 * t  # rad, a slow movement
    out = _run(lp, ramp, 0.01)
    lag = (ramp[-1] - out[-1]) / 0.2  # by how much time the output trails
    assert lag == pytest.approx(lp.delay_s, rel=0.01)


def test_one_euro_lag_is_its_stated_delay() -> None:
    dt = 0.01
    t = np.arange(0.0, 6.0, dt)
    still = OneEuroFilter(min_cutoff_hz=1.0, beta=0.0)
    ramp = 0.1 * t
    out = _run(still, ramp, dt)
    assert (ramp[-1] - out[-1]) / 0.1 == pytest.approx(still.delay_s, rel=0.01)
    fast = OneEuroFilter(min_cutoff_hz=1.0, beta=2.0, d_cutoff_hz=1.0)
    ramp = 1.5 * t
    out = _run(fast, ramp, dt)
    lag = (ramp[-1] - out[-1]) / 1.5
    assert lag == pytest.approx(fast.delay_at_speed_s(1.5), rel=0.01)
    assert lag < 0.3 * fast.delay_s  # moving fast it lags less than at rest


def test_one_euro_smooths_jitter_at_rest() -> None:
    rng = np.random.default_rng(3)
    x = 0.5 + rng.normal(0.0, 0.02, 2000)
    out = _run(OneEuroFilter(min_cutoff_hz=1.0, beta=0.5), x, 0.005)
    assert np.std(out[500:]) < 0.2 * np.std(x)


def test_filters_restart_after_a_dropout_and_check_inputs() -> None:
    for filt in (LowPassFilter(1.0), OneEuroFilter(1.0, 0.3)):
        filt.step(np.zeros(5), 0.01)
        gap = np.zeros(5)
        gap[1] = np.nan
        assert np.isnan(filt.step(gap, 0.01)[1])
        after = filt.step(np.full(5, 0.7), 0.01)
        assert after[1] == 0.7  # passes through, not blended with a stale value
        assert 0.0 < after[0] < 0.7
        np.testing.assert_array_equal(filt.step(np.full(5, 9.0), 0.0), after)  # repeated stamp
        with pytest.raises(ParameterError, match="dt"):
            filt.step(np.zeros(5), -0.01)
        with pytest.raises(ParameterError, match=r"x: must be \(5,\)"):
            filt.step(np.zeros(4), 0.01)
    with pytest.raises(ParameterError, match="min_cutoff_hz"):
        OneEuroFilter(min_cutoff_hz=0.0)
    with pytest.raises(ParameterError, match="cutoff_hz"):
        LowPassFilter(cutoff_hz=-1.0)


# -- mapping ---------------------------------------------------------------------------

ranges = st.lists(st.floats(0.0, 2.5), min_size=5, max_size=5)
positive = st.lists(st.floats(0.05, 2.5), min_size=5, max_size=5)
inputs = st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=5, max_size=5)


@settings(max_examples=200, deadline=None)
@given(
    hf=positive,
    he=ranges,
    af=ranges,
    ae=ranges,
    neutral=st.lists(st.floats(-0.5, 0.5), min_size=5, max_size=5),
    angles=st.lists(inputs, min_size=1, max_size=4),
)
def test_the_mapping_never_leaves_the_affected_range(
    hf: list[float],
    he: list[float],
    af: list[float],
    ae: list[float],
    neutral: list[float],
    angles: list[list[float]],
) -> None:
    m = MirrorMapping(np.array(hf), np.array(he), np.array(af), np.array(ae), np.array(neutral))
    a = np.array(angles)
    out = m.map(a)
    assert out.shape == a.shape
    ok = ~np.isnan(a)
    np.testing.assert_array_equal(np.isnan(out), ~ok)
    assert np.all(out[ok] <= np.broadcast_to(m.affected_flexion_rad, a.shape)[ok])
    assert np.all(out[ok] >= -np.broadcast_to(m.affected_extension_rad, a.shape)[ok])
    ends = m.map(np.vstack([m.healthy_neutral_rad + m.healthy_flexion_rad, m.healthy_neutral_rad]))
    np.testing.assert_allclose(ends, [m.affected_flexion_rad, np.zeros(5)], atol=1e-12)
    finite = np.clip(np.nan_to_num(a, nan=0.0), -10.0, 10.0)
    order = np.sort(finite, axis=0)
    assert np.all(np.diff(m.map(order), axis=0) >= -1e-12)  # monotone


def test_the_mapping_scales_each_side_and_clips() -> None:
    flex, ext = table2_arrays()
    m = MirrorMapping(
        healthy_flexion_rad=np.full(5, 2.0),
        healthy_extension_rad=np.full(5, 0.4),
        affected_flexion_rad=flex * 0.5,
        affected_extension_rad=ext,
    )
    np.testing.assert_allclose(m.map(np.full(5, 1.0)), flex * 0.25)
    np.testing.assert_allclose(m.map(np.full(5, -0.2)), -ext * 0.5)
    np.testing.assert_allclose(m.map(np.full(5, 5.0)), flex * 0.5)  # clipped
    np.testing.assert_allclose(m.map(np.full(5, -3.0)), -ext)
    with pytest.raises(ParameterError, match="healthy_flexion_rad: must be > 0"):
        MirrorMapping(np.zeros(5), np.zeros(5), flex, ext)
    with pytest.raises(ParameterError, match="affected_extension_rad: must be >= 0"):
        MirrorMapping(np.ones(5), np.zeros(5), flex, -ext)
    with pytest.raises(ParameterError, match=r"angles_rad: must be \(\.\.\., 5\)"):
        m.map(np.zeros(4))


def test_healthy_range_from_a_calibration_take() -> None:
    t = np.linspace(0.0, 4.0, 801)
    a = 0.1 + 1.2 * 0.5 * (1 - np.cos(np.pi * t))[:, None] * np.linspace(0.8, 1.2, 5)
    a[5, 2] = 9.0  # a stray frame, ignored by the percentile
    a[10, 3] = np.nan
    flex, ext = healthy_range(a, neutral_rad=np.full(5, 0.15), percentile=99.0)
    np.testing.assert_allclose(flex, 0.1 + 1.2 * np.linspace(0.8, 1.2, 5) - 0.15, atol=0.01)
    np.testing.assert_allclose(ext, 0.05, atol=0.01)
    m = MirrorMapping(flex, ext, *table2_arrays(), healthy_neutral_rad=np.full(5, 0.15))
    assert np.all(np.abs(m.map(a[~np.isnan(a).any(axis=1)])) <= 2.1)


def test_segment_table_is_adult_sized() -> None:
    assert SEGMENTS_M.shape == (5, 3) and np.all((SEGMENTS_M > 0.01) & (SEGMENTS_M < 0.1))

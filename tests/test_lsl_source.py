"""The live LSL source, against real pylsl outlets in this process (loopback)."""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable, Iterator

import numpy as np
import pylsl  # type: ignore[import-untyped]
import pytest

from hardware.takes import AngleSource, LslAngleSource, Sample, SourceError, TakeRecorder
from pamcore.mirror import PAPER_MARKERS, bending_angles_from_points
from tests.mirror_helpers import finger_points, rotation, to_lab

pytestmark = pytest.mark.realtime

Outlet = Callable[..., tuple[pylsl.StreamOutlet, str]]


@pytest.fixture
def outlet() -> Iterator[Outlet]:
    """Make outlets with names no other test (or process on this machine) uses."""
    made: list[pylsl.StreamOutlet] = []

    def make(
        channels: int = 5,
        rate_hz: float = 100.0,
        kind: str = "HandAngles",
        fmt: int = pylsl.cf_float32,
        name: str | None = None,
    ) -> tuple[pylsl.StreamOutlet, str]:
        name = name or f"pamdash-test-{uuid.uuid4().hex[:10]}"
        info = pylsl.StreamInfo(
            name, f"{kind}-{name}", channels, rate_hz, fmt, source_id=f"{name}-{len(made)}"
        )
        made.append(pylsl.StreamOutlet(info))
        return made[-1], name

    yield make
    made.clear()


def pull_until(src: LslAngleSource, n: int, timeout_s: float = 3.0) -> list[Sample]:
    got: list[Sample] = []
    deadline = time.perf_counter() + timeout_s
    while len(got) < n and time.perf_counter() < deadline:
        got += src.pull()
        time.sleep(0.002)
    return got


def test_an_angle_stream_by_name_on_the_local_clock(outlet: Outlet) -> None:
    out, name = outlet()
    with LslAngleSource(name=name, timeout_s=5.0) as src:
        assert isinstance(src, AngleSource)
        assert (src.kind, src.channel_count, src.nominal_rate_hz) == ("angles", 5, 100.0)
        assert abs(src.clock_offset_s) < 0.005  # same machine
        assert src.pull() == []
        pushed = []
        for k in range(20):
            x = np.linspace(0.0, 1.0, 5) * k / 20
            pushed.append((time.perf_counter(), x))
            out.push_sample(x)
            time.sleep(0.01)
        got = pull_until(src, 20)
        assert len(got) == 20
        for (t, a), (t_push, x) in zip(got, pushed, strict=True):
            np.testing.assert_allclose(a, x, atol=1e-6)  # float32 on the wire
            assert a.dtype == np.float64 and a.shape == (5,)
            assert abs(t - t_push) < 0.003  # stamped at push, on perf_counter's clock
        # A sample stamped by its sender 0.5 s ago keeps that stamp: how old it is shows.
        out.push_sample(np.zeros(5), timestamp=pylsl.local_clock() - 0.5)
        ((t, _),) = pull_until(src, 1)
        assert time.perf_counter() - t == pytest.approx(0.5, abs=0.05)
    with pytest.raises(SourceError, match="is closed"):
        src.pull()
    src.close()  # twice is fine


def test_a_stream_by_type_and_a_recorded_take(outlet: Outlet) -> None:
    out, name = outlet(kind="Glove")
    src = LslAngleSource(stream_type=f"Glove-{name}", timeout_s=5.0)
    assert src.stream_name == name
    rec = TakeRecorder(source=name)
    for k in range(30):
        x = np.full(5, 0.02 * k)
        if k in (10, 11):
            x[2] = np.nan  # the sender lost the middle finger for two samples
        out.push_sample(x)
        time.sleep(0.01)
    deadline = time.perf_counter() + 3.0
    while len(rec) < 30 and time.perf_counter() < deadline:
        rec.pull_from(src)
        time.sleep(0.002)
    src.close()
    take = rec.take()
    assert take.n_frames == 30 and take.t_s[0] == 0.0
    assert take.rate_hz == pytest.approx(100.0, rel=0.3)
    np.testing.assert_allclose(take.angles_rad[:, 0], 0.02 * np.arange(30), atol=1e-6)
    assert np.all(np.isfinite(take.angles_rad[:, 2]))  # 20 ms: filled
    assert take.bad == []


def test_wrong_channel_counts_are_refused_with_the_expected_count(outlet: Outlet) -> None:
    _, name = outlet(channels=4)
    with pytest.raises(SourceError) as err:
        LslAngleSource(name=name, timeout_s=5.0)
    assert str(err.value) == (
        f"LSL stream {name!r} has 4 channels; expected 5 (finger angles, rad) "
        f"or 48 (16 markers × x, y, z)"
    )
    _, text = outlet(channels=5, fmt=pylsl.cf_string)
    with pytest.raises(SourceError, match="carries text; expected numbers"):
        LslAngleSource(name=text, timeout_s=5.0)


def test_a_marker_stream_gives_bending_angles(outlet: Outlet) -> None:
    out, name = outlet(channels=48, rate_hz=200.0, kind="Mocap")
    src = LslAngleSource(name=name, timeout_s=5.0)
    assert src.kind == "markers"
    mcp = np.array([[0.1, 0.5, 0.6, 0.7, 0.8], [0.3, 1.0, 1.1, 0.9, 0.6]])
    hand = finger_points(mcp, mcp * 0.8)
    lab = to_lab(hand, rotation(np.array([1.0, 2.0, 0.5]), 0.7), np.array([400.0, 0, 900]), 1e3)
    occluded = lab[1].copy()
    occluded[PAPER_MARKERS.names.index("RING_DIP")] = np.nan
    for frame in (lab[0], lab[1], occluded):
        out.push_sample(frame.ravel())  # x, y, z per marker, in MarkerSet.names order
    got = pull_until(src, 3)
    src.close()
    truth = mcp * 1.8
    np.testing.assert_allclose(got[0][1], truth[0], atol=1e-4)  # float32 millimetres
    np.testing.assert_allclose(got[1][1], truth[1], atol=1e-4)
    assert np.isnan(got[2][1][3]) and np.all(np.isfinite(np.delete(got[2][1], 3)))
    np.testing.assert_allclose(
        bending_angles_from_points(lab.astype(np.float32)), [got[0][1], got[1][1]], atol=1e-6
    )


def test_no_stream_or_two_streams_are_refused(outlet: Outlet) -> None:
    t0 = time.perf_counter()
    with pytest.raises(SourceError, match=r"no LSL stream with name '.*' found within 0.3 s"):
        LslAngleSource(name=f"pamdash-absent-{uuid.uuid4().hex}", timeout_s=0.3)
    assert time.perf_counter() - t0 < 1.0
    _, name = outlet()
    outlet(name=name)
    assert len(pylsl.resolve_byprop("name", name, minimum=2, timeout=5.0)) == 2
    with pytest.raises(SourceError, match=r"2 LSL streams match name .*give source_id"):
        LslAngleSource(name=name, timeout_s=5.0)
    with LslAngleSource(name=name, source_id=f"{name}-1", timeout_s=5.0) as one:
        assert one.stream_name == name
    with pytest.raises(Exception, match="stream_type"):
        LslAngleSource()

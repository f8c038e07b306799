"""The EMG pipeline (pamcore.emg): envelope, stated delay, baseline, onset, offset, switch."""

from __future__ import annotations

import numpy as np
import pytest

from pamcore.emg import (
    EmgEnvelope,
    EmgIntent,
    EmgSettings,
    OnsetDetector,
    check_stream,
    simulate_emg,
)
from pamcore.exceptions import ParameterError

RATE = 2000.0


def _activation(duration_s: float, bursts: list[tuple[float, float, float]]) -> np.ndarray:
    t = np.arange(int(duration_s * RATE)) / RATE
    act = np.zeros_like(t)
    for start, end, level in bursts:
        act[(t >= start) & (t < end)] = level
    return act


def _events(
    x: np.ndarray, chunk: int = 20, settings: EmgSettings | None = None
) -> list[tuple[str, float]]:
    intent = EmgIntent(RATE, x.shape[1], settings)
    t = np.arange(x.shape[0]) / RATE
    out: list[tuple[str, float]] = []
    for k in range(0, x.shape[0], chunk):
        out += [(e.kind, float(e.t_s)) for e in intent.update(t[k : k + chunk], x[k : k + chunk])]
    return out


def test_envelope_of_an_in_band_sine_is_its_rms() -> None:
    env = EmgEnvelope(RATE, 1)
    t = np.arange(int(RATE)) / RATE
    out = env.process((2.0 * np.sin(2 * np.pi * 100.0 * t))[:, None])
    np.testing.assert_allclose(out[-500:, 0], 2.0 / np.sqrt(2.0), rtol=0.03)


def test_movement_artefact_below_the_band_is_removed() -> None:
    env = EmgEnvelope(RATE, 1)
    t = np.arange(int(2 * RATE)) / RATE
    out = env.process((1.0 * np.sin(2 * np.pi * 3.0 * t))[:, None])
    assert out[-1000:, 0].max() < 2e-3  # 3 Hz at 1 V: under 0.2 % of it left


def test_envelope_is_the_same_whatever_the_chunks() -> None:
    x = simulate_emg(_activation(2.0, [(0.5, 1.2, 1.0)]), RATE, np.random.default_rng(3))
    whole = EmgEnvelope(RATE, 1).process(x)
    env = EmgEnvelope(RATE, 1)
    parts = np.concatenate([env.process(x[k : k + 37]) for k in range(0, len(x), 37)])
    np.testing.assert_allclose(parts, whole, rtol=1e-9, atol=1e-15)


def test_stated_delay_is_where_the_envelope_crosses_half_a_step() -> None:
    rng = np.random.default_rng(4)
    act = _activation(3.0, [(1.5, 3.0, 1.0)])
    x = simulate_emg(act, RATE, rng, rest_rms=1e-9, active_rms=1e-4)
    env = EmgEnvelope(RATE, 1)
    out = env.process(x)[:, 0]
    final = np.median(out[int(2.0 * RATE) :])
    # The square of the RMS ramps linearly across the window: half way is the window's
    # centre, half the final mean square: RMS at 1/sqrt(2) of the final level.
    crossing = np.argmax(out >= final / np.sqrt(2.0)) / RATE - 1.5
    assert crossing == pytest.approx(env.delay_s, abs=0.012)
    assert 0.05 <= env.delay_s <= 0.06


def test_a_burst_is_an_onset_then_an_offset() -> None:
    x = simulate_emg(_activation(6.0, [(4.0, 4.6, 0.5)]), RATE, np.random.default_rng(5))[:, :]
    events = _events(x)
    assert [k for k, _ in events] == ["onset", "offset"]
    onset, offset = events[0][1], events[1][1]
    assert 4.0 + 0.15 < onset < 4.0 + 0.35  # the envelope's delay plus min_on_s, and some
    assert 4.6 < offset < 4.6 + 0.25


def test_a_sustained_contraction_is_reported_once() -> None:
    x = simulate_emg(_activation(8.0, [(4.0, 6.5, 0.5)]), RATE, np.random.default_rng(6))
    events = _events(x)
    assert [k for k, _ in events] == ["onset", "sustained", "offset"]
    assert events[1][1] - events[0][1] == pytest.approx(EmgSettings().switch_hold_s, abs=0.011)


def test_refractory_time_holds_off_a_second_onset() -> None:
    bursts = [(3.5, 3.9, 0.5), (4.05, 4.5, 0.5), (6.0, 6.4, 0.5)]
    x = simulate_emg(_activation(7.0, bursts), RATE, np.random.default_rng(7))
    kinds = [k for k, _ in _events(x, settings=EmgSettings(refractory_s=1.0))]
    assert kinds == ["onset", "offset", "onset", "offset"]  # the second burst fell in it
    kinds = [k for k, _ in _events(x, settings=EmgSettings(refractory_s=0.0))]
    assert kinds.count("onset") == 3


@pytest.mark.parametrize("width_s", [0.002, 0.005, 0.01, 0.02])
def test_an_electrode_spike_is_no_onset(width_s: float) -> None:
    x = simulate_emg(_activation(6.0, []), RATE, np.random.default_rng(8))
    t = np.arange(len(x)) / RATE
    x[(t >= 4.0) & (t < 4.0 + width_s), 0] += 2e-3  # 200 rests
    assert _events(x) == []


def test_movement_artefact_is_no_onset() -> None:
    x = simulate_emg(_activation(6.0, []), RATE, np.random.default_rng(9))
    t = np.arange(len(x)) / RATE
    swing = (t >= 4.0) & (t < 4.5)
    x[swing, 0] += 1e-3 * np.sin(2 * np.pi * 3.0 * t[swing])  # 100 rests at 3 Hz
    assert _events(x) == []


def test_two_channels_either_one_triggers() -> None:
    rng = np.random.default_rng(10)
    act = np.stack([_activation(6.0, []), _activation(6.0, [(4.0, 4.6, 0.5)])], axis=1)
    assert [k for k, _ in _events(simulate_emg(act, RATE, rng))] == ["onset", "offset"]


def test_flat_channel_at_rest_is_named() -> None:
    x = simulate_emg(_activation(4.0, []), RATE, np.random.default_rng(11))
    x = np.concatenate([x, np.zeros_like(x)], axis=1)
    with pytest.raises(ParameterError, match="channel 2 is flat"):
        _events(x)


@pytest.mark.parametrize(
    ("rate", "channels", "field"),
    [(500.0, 1, "rate_hz"), (0.0, 1, "rate_hz"), (2000.0, 3, "channels")],
)
def test_a_stream_it_cannot_filter_is_refused(rate: float, channels: int, field: str) -> None:
    with pytest.raises(ParameterError) as err:
        check_stream(rate, channels, 1, EmgSettings())
    assert err.value.field == field


def test_settings_are_checked() -> None:
    with pytest.raises(ParameterError, match="offset_ratio"):
        EmgSettings(onset_ratio=2.0, offset_ratio=3.0)


def test_detector_needs_the_ratio_held_for_min_on() -> None:
    det = OnsetDetector(EmgSettings(min_on_s=0.1, refractory_s=0.0))
    t = np.arange(0, 0.09, 0.001)
    assert det.update(t, np.full(t.size, 10.0)) == []
    assert det.update(np.array([0.2]), np.array([1.0])) == []  # dropped below: starts over
    t = np.arange(0.3, 0.41, 0.001)
    assert [e.kind for e in det.update(t, np.full(t.size, 10.0))] == ["onset"]

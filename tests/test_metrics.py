"""Tracking and oscillation statistics on known errors."""

from __future__ import annotations

import numpy as np
import pytest

from pamcore.exceptions import ParameterError
from pamcore.metrics import error_statistics, oscillation_statistics, tracking_statistics


def test_statistics_of_a_known_error() -> None:
    e = np.array([[0.1], [-0.3], [0.2], [0.0]])
    (s,) = error_statistics(e)
    assert s.max_error_rad == 0.3
    np.testing.assert_allclose(s.mean_error_rad, 0.15)
    np.testing.assert_allclose(s.rmse_rad, np.sqrt((0.01 + 0.09 + 0.04) / 4))
    assert s.rmse_rad >= s.mean_error_rad


def test_windows_are_first_and_last_20_s() -> None:
    t = np.arange(0.0, 100.0, 0.01)
    desired = np.zeros((t.size, 5))
    measured = np.zeros((t.size, 5))
    measured[t < 20.0] = 0.5
    measured[t > 80.0] = 0.1
    stats = tracking_statistics(t, desired, measured)
    np.testing.assert_allclose(stats["index"].initial.mean_error_rad, 0.5)
    np.testing.assert_allclose(stats["index"].stable.mean_error_rad, 0.1, rtol=1e-3)
    assert set(stats) == {"thumb", "index", "middle", "ring", "little"}


def test_oscillation_measure_finds_a_limit_cycle_and_ignores_the_motion() -> None:
    dt = 0.01
    t = np.arange(0.0, 60.0, dt)
    slow = 0.3 * np.sin(2 * np.pi * t / 25.0)  # a passive cycle's worth of error: not ringing
    ring = 0.05 * np.sin(2 * np.pi * 2.5 * t)
    error = np.column_stack([slow, slow + ring])
    command = np.column_stack([100.0 * slow, 100.0 * slow + 10.0 * np.sin(2 * np.pi * 2.5 * t)])
    calm, ringing = oscillation_statistics(dt, error, command)
    assert calm.hf_rms_rad < 1e-3 and calm.hf_command_rms_kpa < 0.1
    gain = 2.5**4 / (1.0 + 2.5**4)  # second-order Butterworth at 1 Hz, run twice: |H(2.5 Hz)|²
    np.testing.assert_allclose(ringing.hf_rms_rad, gain * 0.05 / np.sqrt(2), rtol=0.01)
    np.testing.assert_allclose(ringing.hf_command_rms_kpa, gain * 10.0 / np.sqrt(2), rtol=0.01)
    np.testing.assert_allclose(ringing.dominant_hz, 2.5, atol=0.1)
    assert set(ringing.as_dict()) == {"hf_rms_rad", "hf_command_rms_kpa", "dominant_hz"}


def test_oscillation_measure_of_white_noise_is_its_rms() -> None:
    rng = np.random.default_rng(0)
    noise = 0.005 * rng.standard_normal((20_000, 1))
    (s,) = oscillation_statistics(0.01, noise, np.zeros_like(noise))
    np.testing.assert_allclose(s.hf_rms_rad, 0.005, rtol=0.05)  # 98 % of its band is above 1 Hz


@pytest.mark.parametrize(
    ("dt", "n", "says"), [(0.01, 100, "error_rad"), (0.0, 1000, "dt_s"), (0.01, 1000, "cutoff_hz")]
)
def test_oscillation_measure_rejects_what_it_cannot_measure(dt: float, n: int, says: str) -> None:
    e = np.zeros((n, 5))
    with pytest.raises(ParameterError, match=says):
        oscillation_statistics(dt, e, e, cutoff_hz=60.0 if says == "cutoff_hz" else 1.0)

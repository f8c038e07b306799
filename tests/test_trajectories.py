"""Trajectories: derivatives consistent, passive profile smooth and bounded, playback."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pamcore.exceptions import ParameterError
from pamcore.parameters import N_FINGERS
from pamcore.trajectories import PaperSine, PassiveTrajectory, RecordedTrajectory, Trajectory


def _check_derivatives(traj: Trajectory, t_end: float) -> None:
    dt = 1e-4
    t = np.arange(0.0, t_end, dt)
    pos, vel, acc = traj.evaluate(t)
    np.testing.assert_allclose(np.gradient(pos, dt, axis=0)[2:-2], vel[2:-2], atol=2e-3)
    np.testing.assert_allclose(np.gradient(vel, dt, axis=0)[2:-2], acc[2:-2], atol=2e-2)


def test_paper_sine_is_section_4_3() -> None:
    t = np.array([0.0, 0.5, 1.5])
    pos, _, _ = PaperSine().evaluate(t)
    np.testing.assert_allclose(pos[:, 0], [0.5, 1.0, 0.0], atol=1e-12)
    _check_derivatives(PaperSine(), 4.0)


@settings(max_examples=25, deadline=None)
@given(period=st.floats(2.0, 60.0), hold_frac=st.floats(0.0, 0.4), peak=st.floats(0.0, 1.5))
def test_passive_profile_is_smooth_and_bounded(
    period: float, hold_frac: float, peak: float
) -> None:
    traj = PassiveTrajectory(
        np.full(N_FINGERS, peak), period, period * hold_frac / 2, period * hold_frac / 2
    )
    t = np.linspace(0.0, 3 * period, 20001)
    pos, vel, acc = traj.evaluate(t)
    assert np.all(pos >= -1e-12) and np.all(pos <= peak + 1e-12)
    # Continuity: no jump bigger than the local slope allows.
    step = t[1] - t[0]
    assert np.max(np.abs(np.diff(pos, axis=0))) <= np.max(np.abs(vel)) * step * 1.01 + 1e-12
    assert np.max(np.abs(np.diff(vel, axis=0))) <= np.max(np.abs(acc)) * step * 1.01 + 1e-12


def test_passive_defaults_are_section_4_4() -> None:
    traj = PassiveTrajectory()
    pos, vel, _ = traj.evaluate(np.array([0.0, 12.5, 25.0]))
    np.testing.assert_allclose(pos[:, 1], [0.0, 1.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(vel[:, 1], 0.0, atol=1e-12)
    _check_derivatives(PassiveTrajectory(period_s=4.0, hold_peak_s=0.5), 8.0)


def test_passive_repetitions_end_at_rest_and_fingers_can_be_left_out() -> None:
    peak = np.array([0.0, 1.0, 1.0, 0.0, 0.0])
    traj = PassiveTrajectory(peak, period_s=10.0, repetitions=2)
    pos, _, _ = traj.evaluate(np.array([5.0, 15.0, 25.0, 100.0]))
    np.testing.assert_allclose(pos[:, 0], 0.0)
    np.testing.assert_allclose(pos[:, 1], [1.0, 1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"period_s": 0.0}, "period_s"),
        ({"period_s": float("nan")}, "period_s"),
        ({"period_s": 10.0, "hold_peak_s": 6.0, "hold_rest_s": 6.0}, "period_s"),
        ({"repetitions": 0}, "repetitions"),
        ({"peak_rad": np.full(N_FINGERS, 4.0)}, "peak_rad"),
        ({"peak_rad": np.ones(3)}, "peak_rad"),
    ],
)
def test_passive_refuses_bad_settings(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ParameterError) as err:
        PassiveTrajectory(**kwargs)  # type: ignore[arg-type]
    assert err.value.field == field


def test_recorded_playback_resamples_and_filters() -> None:
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, 10.0, 800))
    truth = 0.5 * (1 - np.cos(2 * np.pi * t / 5.0))
    noisy = truth[:, None] + rng.normal(0.0, 0.02, (t.size, N_FINGERS))
    traj = RecordedTrajectory(t, noisy, rate_hz=100.0, cutoff_hz=1.0)
    grid = np.linspace(1.0, 8.0, 200)
    pos, vel, _ = traj.evaluate(grid - t[0])
    expected = 0.5 * (1 - np.cos(2 * np.pi * grid / 5.0))
    assert np.max(np.abs(pos[:, 0] - expected)) < 0.02
    exp_vel = 0.5 * 2 * np.pi / 5.0 * np.sin(2 * np.pi * grid / 5.0)
    assert np.max(np.abs(vel[:, 0] - exp_vel)) < 0.1


def test_recorded_refuses_bad_recordings() -> None:
    t = np.array([0.0, 1.0, 1.0])
    with pytest.raises(ParameterError, match="strictly increasing"):
        RecordedTrajectory(t, np.zeros((3, N_FINGERS)))
    with pytest.raises(ParameterError, match="finite"):
        RecordedTrajectory(np.array([0.0, 1.0]), np.full((2, N_FINGERS), np.nan))

"""Section 3.2.1 and Appendix A: centres, widths and P."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay

from pamcore.controllers.rbfnn import lyapunov_p
from pamcore.kmeans import grid_layout, improved_kmeans_layout, kmeans_plus_plus
from pamcore.trajectories import PaperSine, PassiveTrajectory


@given(kp=st.floats(0.1, 1e4), kd=st.floats(0.1, 1e4), q=st.floats(1e-2, 1e4))
def test_p_is_symmetric_positive_definite_and_solves_a8(kp: float, kd: float, q: float) -> None:
    p = lyapunov_p(kp, kd, q)
    lam = np.array([[0.0, 1.0], [-kp, -kd]])
    np.testing.assert_allclose(p, p.T)
    assert np.all(np.linalg.eigvalsh(p) > 0.0)
    np.testing.assert_allclose(lam.T @ p + p @ lam, -q * np.eye(2), atol=1e-6 * q * max(1, kd))


def test_paper_settings_p() -> None:
    """Q = 500 I, kp = 30, kd = 50 (Section 4.3)."""
    np.testing.assert_allclose(
        lyapunov_p(30.0, 50.0, 500.0), [[3430 / 6, 25 / 3], [25 / 3, 31 / 6]]
    )


def _samples(kind: str) -> np.ndarray:
    t = np.arange(0.0, 50.0, 0.01)
    traj = PaperSine() if kind == "sine" else PassiveTrajectory()
    pos, vel, _ = traj.evaluate(t)
    return np.column_stack([pos[:, 1], vel[:, 1]])


@pytest.mark.slow
@settings(max_examples=20, deadline=None)
@given(
    k=st.integers(2, 20), seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(["sine", "passive"])
)
def test_centres_inside_sample_hull_and_widths_positive(k: int, seed: int, kind: str) -> None:
    samples = _samples(kind)
    layout = improved_kmeans_layout(samples, k, np.random.default_rng(seed))
    hull = Delaunay(samples)
    assert np.all(hull.find_simplex(layout.centres, tol=1e-9) >= 0)
    assert np.all(layout.widths > 0.0)
    assert layout.centres.shape == (k, 2)


def test_kmeans_plus_plus_picks_distinct_samples() -> None:
    samples = _samples("sine")
    c = kmeans_plus_plus(samples, 10, np.random.default_rng(1))
    assert len({tuple(row) for row in c}) == 10
    assert all(any(np.array_equal(row, s) for s in samples) for row in c)


def test_kmeans_beats_grid_on_quantisation_error() -> None:
    """The point of the improved k-means: samples lie closer to their nearest centre."""
    samples = _samples("sine")
    km = improved_kmeans_layout(samples, 10, np.random.default_rng(0)).centres
    grid = grid_layout(samples, 10).centres

    def distortion(c: np.ndarray) -> float:
        return float(np.mean(np.min(np.sum((samples[:, None] - c[None]) ** 2, axis=2), axis=1)))

    assert distortion(km) < 0.5 * distortion(grid)

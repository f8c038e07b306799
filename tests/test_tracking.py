"""The paper's controller on the paper twin: it tracks without ringing, whatever the seed,
the time step or the integrator's sub-steps (docs/plant.md, docs/results.md).

The paper's RBFNNO at the paper's settings (Q = 500 I, kp = 30, kd = 50, γ = 1200,
10 nodes, dt = 0.01 s), passive protocol (1.2 rad, 25 s cycle) for 2000 s; the stable
window is the last 10 cycles. What the twin does *not* reproduce, Table 3's error level,
is measured in ``benchmarks/twin_error_budget.py`` and discussed in docs/results.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from pamcore.metrics import high_passed_rms
from pamcore.parameters import FINGERS
from pamcore.plant_config import PlantConfig
from pamcore.simulation import TrackingRun
from pamcore.tracking import TrackingExperiment

pytestmark = pytest.mark.slow

LONG_PAMS = [FINGERS.index(f) for f in ("index", "middle", "ring")]
SHORT_PAMS = [FINGERS.index(f) for f in ("thumb", "little")]
STABLE_S = 250.0  # the passive protocol's last 10 cycles
DT_S = 0.01


def _passive(plant: PlantConfig, seed: int = 0, dt_s: float = DT_S) -> TrackingRun:
    return TrackingExperiment("rbfnno", plant, "passive", 2000.0, dt_s, 10, seed).run()


def _stable(run: TrackingRun) -> np.ndarray:
    return np.asarray(run.t_s > run.t_s[-1] - STABLE_S)


def _stable_mean_error(run: TrackingRun) -> np.ndarray:
    err = (run.desired_rad - run.measured_rad)[_stable(run)]
    return np.asarray(np.abs(err).mean(axis=0))


@pytest.fixture(scope="module")
def seeded_runs(paper_twin: PlantConfig) -> list[TrackingRun]:
    return [_passive(paper_twin, seed) for seed in range(5)]


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.xdist_group("seeded_runs")
def test_paper_rbfnno_does_not_ring_on_the_twin(seeded_runs: list[TrackingRun], seed: int) -> None:
    """Above 1 Hz the error stays under 0.03 rad RMS and chamber A's command under 10 kPa RMS,
    on every finger: Figure 17's "error convergence is fast" with no limit cycle."""
    run = seeded_runs[seed]
    stable = _stable(run)
    err = (run.desired_rad - run.measured_rad)[stable]
    hf_error = high_passed_rms(err, DT_S)
    hf_command = high_passed_rms(run.pressure_cmd_kpa[stable, :, 0], DT_S)
    assert np.all(hf_error <= 0.03), dict(zip(FINGERS, hf_error.round(4), strict=True))
    assert np.all(hf_command <= 10.0), dict(zip(FINGERS, hf_command.round(2), strict=True))


@pytest.mark.xdist_group("seeded_runs")
def test_short_pams_jitter_more_than_long_ones(seeded_runs: list[TrackingRun]) -> None:
    """Section 4.4: the shorter PAMs' "jitter and vibration are more pronounced"."""
    for run in seeded_runs:
        stable = _stable(run)
        hf = high_passed_rms((run.desired_rad - run.measured_rad)[stable], DT_S)
        assert hf[SHORT_PAMS].min() > hf[LONG_PAMS].max()


def test_halving_the_time_step_changes_little(
    paper_twin: PlantConfig, seeded_runs: list[TrackingRun]
) -> None:
    """The error is the plant's, not the discretisation's: dt 0.005 s moves each finger's
    stable mean error by at most 25 %."""
    base = _stable_mean_error(seeded_runs[0])
    half = _stable_mean_error(_passive(paper_twin, dt_s=DT_S / 2))
    np.testing.assert_allclose(half, base, rtol=0.25)


def test_four_times_the_substeps_changes_almost_nothing(
    paper_twin: PlantConfig, seeded_runs: list[TrackingRun]
) -> None:
    """The integrator has converged: 4× the RK4 sub-steps moves the stable mean error < 2 %."""
    rig = paper_twin.rig.model_copy(update={"substeps": 4 * paper_twin.rig.substeps})
    fine = _stable_mean_error(_passive(PlantConfig(rig, paper_twin.fingers)))
    np.testing.assert_allclose(fine, _stable_mean_error(seeded_runs[0]), rtol=0.02)


@pytest.fixture(scope="module")
def sine_runs(paper_twin: PlantConfig) -> dict[str, TrackingRun]:
    return {
        c: TrackingExperiment(c, paper_twin, "paper-sine", 2000.0, DT_S).run()
        for c in ("rbfnno", "pid", "fuzzy-pid", "bpnn")
    }


@pytest.mark.parametrize("finger", FINGERS)
@pytest.mark.xdist_group("sine_runs")
def test_rbfnno_settles_on_the_paper_sine(sine_runs: dict[str, TrackingRun], finger: str) -> None:
    s = sine_runs["rbfnno"].statistics()[finger]
    assert s.stable.mean_error_rad < 0.7 * s.initial.mean_error_rad


@pytest.mark.parametrize("baseline", ["pid", "fuzzy-pid", "bpnn"])
@pytest.mark.xdist_group("sine_runs")
def test_rbfnno_beats_the_baselines_on_the_paper_sine(
    sine_runs: dict[str, TrackingRun], baseline: str
) -> None:
    """Figure 17: RBFNNO against fuzzy PID and BP-PID (and PID), stable window, every finger."""
    ours = sine_runs["rbfnno"].statistics()
    other = sine_runs[baseline].statistics()
    for finger in FINGERS:
        assert ours[finger].stable.mean_error_rad < 0.5 * other[finger].stable.mean_error_rad

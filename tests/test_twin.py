"""The digital twin: determinism, the statics the paper measured (Table 2, the hysteresis loop),
rig effects."""

from __future__ import annotations

import numpy as np
import pytest

from pamcore.controllers import make_controller
from pamcore.controllers.setup import ControllerSetup
from pamcore.model import static_angle
from pamcore.parameters import FINGERS, N_FINGERS, table2_arrays
from pamcore.plant import SETPOINT_A, DigitalTwin, pam_model
from pamcore.plant_config import PlantConfig
from pamcore.simulation import simulate
from pamcore.sweep import SweepResult, quasi_static_sweep
from pamcore.trajectories import PaperSine


def test_same_seed_same_run_bit_for_bit(
    paper_twin: PlantConfig, sine_setup: ControllerSetup
) -> None:
    runs = [
        simulate(make_controller("rbfnno", sine_setup), paper_twin, PaperSine(), 20.0, 0.01, seed)
        for seed in (7, 7, 8)
    ]
    np.testing.assert_array_equal(runs[0].measured_rad, runs[1].measured_rad)
    np.testing.assert_array_equal(runs[0].pressure_cmd_kpa, runs[1].pressure_cmd_kpa)
    assert not np.array_equal(runs[0].measured_rad, runs[2].measured_rad)


def test_digital_twin_stepping_is_seeded(paper_twin: PlantConfig) -> None:
    traces = []
    for seed in (3, 3):
        twin = DigitalTwin(paper_twin, seed)
        out = []
        for _ in range(200):
            twin.step(np.full(N_FINGERS, 90.0), np.zeros(N_FINGERS), 0.01)
            out.append(twin.measure()[0])
        traces.append(np.array(out))
    np.testing.assert_array_equal(traces[0], traces[1])


def _quasi_static(plant: PlantConfig, pressures: np.ndarray, chamber: int) -> np.ndarray:
    """True angle after holding each pressure in turn for 5 s (noise-free twin)."""
    twin = DigitalTwin(plant, 0)
    out = []
    for p in pressures:
        cmd = [np.zeros(N_FINGERS), np.zeros(N_FINGERS)]
        cmd[chamber][:] = p
        for _ in range(500):
            twin.step(cmd[0], cmd[1], 0.01)
        out.append(twin.true_angle_rad)
    return np.array(out)


def _quiet(plant: PlantConfig) -> PlantConfig:
    return plant.with_fingers(pressure_ripple_kpa=0.0, sensor_noise_rad=0.0)


def test_twin_without_hysteresis_settles_on_the_static_model(paper_twin: PlantConfig) -> None:
    plant = _quiet(paper_twin).with_fingers(hysteresis_torque_n_m=0.0, valve_deadband_kpa=0.0)
    model = pam_model(plant)
    angles = _quasi_static(plant, np.array([60.0, 120.0, 180.0]), 0)
    expected = static_angle(
        model,
        np.array([60.0, 120.0, 180.0])[:, None],
        0.0,
        plant.column("finger_flexion_stiffness_n_m_rad"),
    )
    np.testing.assert_allclose(angles, expected, atol=np.radians(0.5))


def test_hysteresis_band_straddles_the_static_model(paper_twin: PlantConfig) -> None:
    """Up and down the same pressures, the two branches straddle the backbone, every finger."""
    plant = _quiet(paper_twin)
    up = np.linspace(0.0, 180.0, 10)
    path = _quasi_static(plant, np.concatenate([up, up[::-1]]), 0)
    rising, falling = path[:10], path[10:][::-1]
    mid = slice(3, 7)
    assert np.all(falling[mid] > rising[mid])  # deflation lags inflation
    stiffness = plant.column("finger_flexion_stiffness_n_m_rad")
    backbone = static_angle(pam_model(plant), up[mid, None], 0.0, stiffness)
    assert np.all(rising[mid] < backbone) and np.all(falling[mid] > backbone)


@pytest.fixture(scope="module")
def sweep(paper_twin: PlantConfig) -> SweepResult:
    return quasi_static_sweep(paper_twin)


def test_quasi_static_sweep_reaches_table2(sweep: SweepResult) -> None:
    """Chamber A at 180 kPa and chamber B at 60 kPa, quasi-statically, as Table 2 was read:
    each finger's flexion and extension within ±5° (docs/plant.md)."""
    flex, ext = table2_arrays()
    np.testing.assert_allclose(np.degrees(sweep.flexion_at_max_rad), np.degrees(flex), atol=5.0)
    np.testing.assert_allclose(np.degrees(sweep.extension_at_max_rad), np.degrees(ext), atol=5.0)


def test_thumb_hysteresis_loop_is_narrower_than_the_index_fingers(sweep: SweepResult) -> None:
    """Section 4.4: "the hysteresis effect of the thumb is slightly smaller than that of the
    index finger"; read as the loop's width at 90 kPa."""
    gap = dict(zip(FINGERS, sweep.hysteresis_gap_rad, strict=True))
    assert 0.0 < gap["thumb"] < gap["index"]


def test_valve_dead_band_holds_small_reversals(paper_twin: PlantConfig) -> None:
    """A command that turns back by less than the valve's dead band does not move the valve;
    one that turns back by more does, and a vented command always vents."""
    twin = DigitalTwin(_quiet(paper_twin), 0)
    band = paper_twin.fingers[0].valve_deadband_kpa
    zeros = np.zeros(N_FINGERS)
    for cmd, expected in (
        (100.0, 100.0 - band / 2),
        (100.0 - 0.8 * band, 100.0 - band / 2),
        (100.0 - 2 * band, 100.0 - 1.5 * band),
        (0.0, 0.0),
    ):
        twin.step(np.full(N_FINGERS, cmd), zeros, 0.01)
        np.testing.assert_allclose(twin.state[:, SETPOINT_A], expected)


def test_sensor_is_noisy_and_quantised(paper_twin: PlantConfig) -> None:
    twin = DigitalTwin(paper_twin, 1)
    readings = np.array([twin.measure()[0] for _ in range(500)])
    res = paper_twin.column("sensor_resolution_rad")
    np.testing.assert_allclose(readings / res, np.round(readings / res), atol=1e-9)
    std = readings.std(axis=0)
    np.testing.assert_allclose(std, paper_twin.column("sensor_noise_rad"), rtol=0.25)


def test_chambers_vent_slower_than_they_fill(paper_twin: PlantConfig) -> None:
    twin = DigitalTwin(_quiet(paper_twin), 0)
    a = np.zeros(N_FINGERS)
    fill = vent = 0
    a[:] = 100.0
    while twin.measure()[1][1, 0] < 90.0:
        twin.step(a, np.zeros(N_FINGERS), 0.001)
        fill += 1
    a[:] = 0.0
    while twin.measure()[1][1, 0] > 10.0:
        twin.step(a, np.zeros(N_FINGERS), 0.001)
        vent += 1
    assert vent > fill


def test_spasticity_resists_fast_extension_only(paper_twin: PlantConfig) -> None:
    """Same fall from flexion, with and without the spastic term: it slows the fall."""
    base = _quiet(paper_twin).with_fingers(spastic_threshold_rad_s=0.1)
    falls = []
    for gain in (0.0, 0.05):
        twin = DigitalTwin(base.with_fingers(spastic_gain_n_m_s_rad=gain), 0)
        for _ in range(300):
            twin.step(np.full(N_FINGERS, 150.0), np.zeros(N_FINGERS), 0.01)
        start = twin.true_angle_rad
        for _ in range(15):
            twin.step(np.zeros(N_FINGERS), np.full(N_FINGERS, 60.0), 0.01)
        falls.append(start - twin.true_angle_rad)
    assert np.all(falls[1] < falls[0])

"""The simulated patient: voluntary torque on the twin, intent and fatigue (pamcore.patient)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.clock import VirtualClock
from hardware.config import SimulatedGloveConfig, SimulatedPatientConfig
from hardware.drivers.simulated import SimulatedGlove
from pamcore.exceptions import ParameterError
from pamcore.model import solve_static_angle
from pamcore.parameters import N_FINGERS
from pamcore.patient import PatientParameters, SimulatedPatient, fatigue_step
from pamcore.plant import K_CUB, K_EXT, K_FLEX, K_LIN, DigitalTwin
from pamcore.plant_config import PlantConfig

ZEROS = np.zeros(N_FINGERS)


def _all(value: float) -> np.ndarray:
    return np.full(N_FINGERS, value)


def _still(plant: PlantConfig) -> PlantConfig:
    """No ripple, noise or hysteresis: the static angle is the model's."""
    return plant.with_fingers(
        pressure_ripple_kpa=0.0, sensor_noise_rad=0.0, hysteresis_torque_n_m=0.0
    )


def _hold(twin: DigitalTwin, seconds: float, dt: float = 0.01) -> None:
    for _ in range(round(seconds / dt)):
        twin.step(ZEROS, ZEROS, dt)


def test_maximal_effort_leaves_exp_of_minus_t_over_tau() -> None:
    """Held maximal effort: capacity left is exp(-t/τ_fatigue), whatever the step length."""
    p = PatientParameters(_all(0.04), _all(0.02), fatigue_time_constant_s=90.0)
    fine, coarse = SimulatedPatient(p), SimulatedPatient(p)
    fine.set_intent(1.0)
    coarse.set_intent(1.0)
    for _ in range(9000):
        fine.advance(0.01)
    for _ in range(9):
        coarse.advance(10.0)
    flex, ext = fine.capacity_n_m()
    np.testing.assert_allclose(flex, 0.04 * math.exp(-1.0), rtol=1e-9)
    np.testing.assert_allclose(ext, 0.02 * math.exp(-1.0), rtol=1e-9)
    np.testing.assert_allclose(fine.fatigue, coarse.fatigue, rtol=1e-12)


def test_rest_restores_capacity_with_the_recovery_time_constant() -> None:
    f = fatigue_step(np.full(N_FINGERS, 0.5), ZEROS, 300.0, 90.0, 300.0)
    np.testing.assert_allclose(f, 0.5 * math.exp(-1.0))
    half = fatigue_step(ZEROS, np.full(N_FINGERS, 0.5), 1e6, 90.0, 300.0)
    # a half effort for ever: a/(a+b) with a = 0.5/90, b = 0.5/300
    np.testing.assert_allclose(half, (0.5 / 90) / (0.5 / 90 + 0.5 / 300))


def test_torque_follows_intent_and_direction() -> None:
    patient = SimulatedPatient(
        PatientParameters(np.array([0.01, 0.02, 0.03, 0.04, 0.05]), _all(0.02))
    )
    patient.set_intent([1.0, 0.5, 0.0, -0.5, -1.0])
    np.testing.assert_allclose(patient.torque_n_m(), [0.01, 0.01, 0.0, -0.01, -0.02])


@pytest.mark.parametrize("intent", [1.5, -1.01, math.nan])
def test_intent_outside_minus_one_to_one_is_refused(intent: float) -> None:
    with pytest.raises(ParameterError, match="intent"):
        SimulatedPatient(PatientParameters.paralysed()).set_intent(intent)


def test_negative_capacity_is_refused() -> None:
    with pytest.raises(ParameterError, match="flexion_capacity_n_m"):
        PatientParameters(_all(-0.01), ZEROS)


def test_a_vented_glove_bends_as_far_as_the_patient_can_push(paper_twin: PlantConfig) -> None:
    """Flexing and extending with vented chambers, the finger settles where the patient's
    torque meets the PAM's and the finger's stiffness (Eq. 21 static)."""
    flex, ext = np.array([0.03, 0.05, 0.04, 0.05, 0.02]), np.array([0.01, 0.02, 0.02, 0.01, 0.01])
    twin = DigitalTwin(_still(paper_twin), 0, PatientParameters(flex, ext, 1e5))
    p = twin.params
    twin.set_intent(1.0)
    _hold(twin, 4.0)
    expected = solve_static_angle(p[:, K_LIN] + p[:, K_FLEX], p[:, K_CUB], flex)
    np.testing.assert_allclose(twin.true_angle_rad, expected, rtol=0.01)
    twin.set_intent(-1.0)
    _hold(twin, 4.0)
    expected = solve_static_angle(p[:, K_LIN] + p[:, K_EXT], p[:, K_CUB], -ext)
    np.testing.assert_allclose(twin.true_angle_rad, expected, rtol=0.01)


def test_fatigue_lowers_the_reach_over_a_session(paper_twin: PlantConfig) -> None:
    twin = DigitalTwin(_still(paper_twin), 0, PatientParameters(_all(0.05), ZEROS, 20.0))
    twin.set_intent(1.0)
    p = twin.params
    for held_s in (2.0, 20.0):
        _hold(twin, held_s)
    # 22 s of maximal effort leave exp(-22/20) of the capacity: the static angle of that torque
    left = 0.05 * math.exp(-22.0 / 20.0)
    expected = solve_static_angle(p[:, K_LIN] + p[:, K_FLEX], p[:, K_CUB], left)
    # the finger lags the falling torque by its own time constant (c_f/K, about 0.7 s here:
    # 3.5 % of the torque at τ_fatigue = 20 s), so a little above
    np.testing.assert_allclose(twin.true_angle_rad, expected * 1.03, rtol=0.03)
    # and well below where the fresh patient reached
    fresh = solve_static_angle(p[:, K_LIN] + p[:, K_FLEX], p[:, K_CUB], 0.05)
    assert np.all(twin.true_angle_rad < 0.5 * fresh)


def test_without_a_patient_the_twin_is_unchanged(paper_twin: PlantConfig) -> None:
    """A paralysed patient is the twin as it always was, bit for bit."""
    runs = []
    for patient in (None, PatientParameters.paralysed()):
        twin = DigitalTwin(paper_twin, 4, patient)
        for _ in range(300):
            twin.step(np.full(N_FINGERS, 120.0), ZEROS, 0.01)
        runs.append(twin.measure()[0])
    np.testing.assert_array_equal(runs[0], runs[1])


def test_simulated_glove_patient_obeys_the_instruction() -> None:
    clock = VirtualClock()
    config = SimulatedGloveConfig(patient=SimulatedPatientConfig(flexion_capacity_n_m=0.05))
    glove = SimulatedGlove(config, clock)
    glove.connect()
    glove.instruct(np.array([1.0, 0.0, 0.0, 0.0, 0.0]))
    for _ in range(300):
        clock.advance(0.01)
        frame = glove.read_frame()
    assert frame.angles_rad[0] > 0.3
    assert np.all(np.abs(frame.angles_rad[1:]) < 0.05)

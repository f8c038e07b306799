"""Glove assessments on twins whose patient the assessment is not told about: the active range
follows the voluntary capacity, the resistance index recovers stiffness and the spastic
gain, a patient pushing against the glove makes it yield, and five fingers take under two
minutes (``hardware.assessment``, ``pamcore.assessment``, docs/assessments.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hardware.assessment import (
    PASSIVE_MARGIN_RAD,
    AssessmentOutcome,
    Test,
    make_assessment,
    run_assessment,
)
from hardware.clock import VirtualClock
from hardware.config import SimulatedGloveConfig, SimulatedPatientConfig
from hardware.drivers.simulated import SimulatedGlove
from hardware.safety import Alarm, SafetySupervisor
from pamcore.assessment import FAST_SPEED_RAD_S, SLOW_SPEED_RAD_S
from pamcore.controllers import DEFAULT_CONTROLLER
from pamcore.identification import plant_toml
from pamcore.model import solve_static_angle
from pamcore.parameters import N_FINGERS, table2_arrays
from pamcore.plant import K_CUB, K_FLEX, K_LIN, pack_parameters, pam_model
from pamcore.plant_config import PlantConfig

ALL: tuple[Test, ...] = ("active_range", "passive_range", "resistance")


def _assess(
    tmp_path: Path,
    plant: PlantConfig,
    seed: int = 0,
    patient: SimulatedPatientConfig | None = None,
    tests: tuple[Test, ...] = ALL,
    glove_type: type[SimulatedGlove] = SimulatedGlove,
) -> tuple[AssessmentOutcome, SafetySupervisor, float]:
    """The assessment as a session runs it (the supervisor with the session's limits), on a
    virtual clock; what it measured, the supervisor, and how long it took, s."""
    path = tmp_path / f"plant-{seed}.toml"
    path.write_text(plant_toml(plant))
    clock = VirtualClock()
    glove = glove_type(SimulatedGloveConfig(plant=path, seed=seed, patient=patient), clock)
    glove.connect()
    flex, ext = table2_arrays()
    everyone = np.ones(N_FINGERS, dtype=bool)
    model = pam_model(PlantConfig.paper_twin())
    protocol, _, limits = make_assessment(tests, flex, ext, everyone, model, DEFAULT_CONTROLLER)
    supervisor = SafetySupervisor(glove, limits, clock=clock)
    outcome = run_assessment(glove, supervisor, protocol, clock)
    glove.disconnect()
    return outcome, supervisor, clock.now()


class SpasmGlove(SimulatedGlove):
    """A patient whose index finger, from 3 s into the test, extends with all they have,
    whatever they are asked (a spasm of the extensors, or a patient fighting the glove)."""

    def instruct(self, intent: np.ndarray) -> None:
        if self.elapsed_s() > 3.0:
            intent = np.where(np.arange(N_FINGERS) == 1, -1.0, intent)
        super().instruct(intent)


@pytest.fixture(scope="module")
def paper() -> PlantConfig:
    return PlantConfig.paper_twin()


def test_active_range_is_where_the_patients_own_torque_takes_the_finger(
    tmp_path: Path, paper: PlantConfig
) -> None:
    """Hidden capacities, different per finger; with the glove vented the finger reaches the
    static angle of that torque (less the hysteresis the twin has, within 0.08 rad)."""
    capacity = [0.02, 0.05, 0.03, 0.04, 0.015]
    patient = SimulatedPatientConfig(flexion_capacity_n_m=capacity, extension_capacity_n_m=0.01)
    outcome, supervisor, _ = _assess(tmp_path, paper, 1, patient, ("active_range",))
    p = pack_parameters(paper)
    expected = solve_static_angle(p[:, K_LIN] + p[:, K_FLEX], p[:, K_CUB], np.array(capacity))
    assert outcome.active_flexion_rad is not None
    got = np.array(outcome.active_flexion_rad)
    np.testing.assert_allclose(got, expected, atol=0.08)
    assert np.all(got < expected + 0.01)  # hysteresis and fatigue only take away
    assert list(np.argsort(got)) == list(np.argsort(capacity))  # the ordering, exactly
    # and a patient without voluntary torque does not move
    outcome, _, _ = _assess(tmp_path, paper, 2, None, ("active_range",))
    assert max(outcome.active_flexion_rad or [1.0]) < 0.03
    assert not [e for e in supervisor.history if e.latched]


def _velocity_part(plant: PlantConfig, index: int, slow: float, fast: float) -> float:
    """What the index should read on this twin: the finger's damping, and the spastic
    gain over the part of the fast stretch above the threshold (the fit's two speeds)."""
    f = plant.fingers[index]
    above = max(fast - f.spastic_threshold_rad_s, 0.0) - max(slow - f.spastic_threshold_rad_s, 0.0)
    return f.finger_damping_n_m_s_rad + f.spastic_gain_n_m_s_rad * above / (fast - slow)


def test_resistance_index_recovers_stiffness_and_spasticity(
    tmp_path: Path, paper: PlantConfig
) -> None:
    """Three twins the assessment is not told about: the paper's, one with stiffer fingers,
    one spastic. The static part recovers the finger's stiffness, the velocity-dependent
    part its damping plus the spastic gain above the threshold, and the ordering holds."""
    twins = {
        "paper": paper,
        "stiff": paper.with_fingers(finger_flexion_stiffness_n_m_rad=0.02),
        "spastic": paper.with_fingers(spastic_gain_n_m_s_rad=0.05),
    }
    got = {}
    for seed, (name, plant) in enumerate(twins.items()):
        outcome, supervisor, _ = _assess(tmp_path, plant, seed, None, ("resistance",))
        assert outcome.resistance is not None and all(outcome.resistance), outcome.notes
        assert not [e for e in supervisor.history if e.alarm is Alarm.PATIENT_PUSH]
        got[name] = outcome.resistance
        for i, r in enumerate(outcome.resistance):
            assert r is not None
            want_k = plant.fingers[i].finger_flexion_stiffness_n_m_rad
            assert abs(r.stiffness_n_m_rad - want_k) < 0.004, (name, i, r)
            want_c = _velocity_part(plant, i, r.slow_rad_s, r.fast_rad_s)
            assert abs(r.velocity_n_m_s_rad - want_c) < 0.15 * want_c, (name, i, r, want_c)
            # the stated speeds, as far as the glove can: the short PAMs extend slower
            assert abs(r.slow_rad_s - SLOW_SPEED_RAD_S) < 0.06
            assert 0.6 < r.fast_rad_s < FAST_SPEED_RAD_S * 1.15
            assert r.fast_kpa > r.slow_kpa
    for i in range(N_FINGERS):
        assert got["stiff"][i].stiffness_n_m_rad > got["paper"][i].stiffness_n_m_rad + 0.005  # type: ignore[union-attr]
        assert got["spastic"][i].velocity_n_m_s_rad > got["paper"][i].velocity_n_m_s_rad  # type: ignore[union-attr]
        assert got["spastic"][i].fast_kpa > got["paper"][i].fast_kpa  # type: ignore[union-attr]


def test_five_fingers_all_three_tests_in_under_two_minutes(
    tmp_path: Path, paper: PlantConfig
) -> None:
    patient = SimulatedPatientConfig(flexion_capacity_n_m=0.04, extension_capacity_n_m=0.01)
    outcome, supervisor, took = _assess(tmp_path, paper, 3, patient)
    assert took < 120.0
    assert outcome.passive_flexion_rad is not None and outcome.active_flexion_rad is not None
    flex, _ = table2_arrays()
    passive = np.array(outcome.passive_flexion_rad, dtype=float)
    # the glove takes the fingers further than the patient does, never past range + margin
    assert np.all(passive > np.array(outcome.active_flexion_rad) + 0.3)
    assert np.all(passive <= flex + PASSIVE_MARGIN_RAD + 0.02)
    assert outcome.resistance is not None and all(outcome.resistance)
    assert not [
        e
        for e in supervisor.history
        if e.priority.value in ("high", "medium") and e.alarm is not Alarm.ANGLE_SOFT_LIMIT
    ]


def test_a_patient_pushing_against_the_glove_makes_it_yield(
    tmp_path: Path, paper: PlantConfig
) -> None:
    """The index finger extends with all the patient has while the passive test flexes it:
    the supervisor vents that finger (``patient_push``), the others go on, and the index
    gets no passive range."""
    patient = SimulatedPatientConfig(flexion_capacity_n_m=0.0, extension_capacity_n_m=0.05)
    outcome, supervisor, _ = _assess(tmp_path, paper, 4, patient, ("passive_range",), SpasmGlove)
    pushes = [e for e in supervisor.history if e.alarm is Alarm.PATIENT_PUSH]
    assert pushes and {e.finger for e in pushes} == {"index"}
    assert not pushes[0].latched and not supervisor.faulted
    assert "against chamber A" in pushes[0].message
    assert outcome.passive_flexion_rad is not None
    assert outcome.passive_flexion_rad[1] is None
    assert all(
        v is not None and v > 1.0 for i, v in enumerate(outcome.passive_flexion_rad) if i != 1
    )
    assert any("index: pushed against the glove" in n for n in outcome.notes)

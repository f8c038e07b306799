"""Active assist-as-needed training in the control loop, on the twin with a simulated patient."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.active import min_jerk
from hardware.clock import VirtualClock
from hardware.config import SimulatedGloveConfig, SimulatedPatientConfig
from hardware.drivers.simulated import SimulatedGlove
from hardware.supervised import active_virtual_rig
from pamcore.plant_config import PlantConfig
from pamcore.robustness import varied_plant
from tests.active_helpers import (
    GrowingPatientGlove,
    ResistingPatientGlove,
    active_spec,
    patient_glove,
    repetitions,
)


def test_a_patient_growing_stronger_sees_the_assistance_fall() -> None:
    clock = VirtualClock()
    spec = active_spec(repetitions=14)
    rig = active_virtual_rig(GrowingPatientGlove(clock, final_n_m=0.06, over_s=50.0), spec)
    reps = repetitions(rig.run(300.0))
    assert len(reps) == 14 and rig.supervisor.state == "ok"
    levels = np.array([r.level[1] for r in reps])  # the index finger's
    # Too weak at first: the glove starts and fully assists; strong at the end: it fades.
    assert reps[0].initiated_by == "glove" and levels[:2].min() == 1.0
    assert all(r.initiated_by == "patient" for r in reps[-5:])
    assert levels[-1] < 0.5 * levels[:4].mean()
    assert np.all(np.diff(levels[-6:]) < 0)  # falling, repetition after repetition
    assert all(bool(np.all(r.success)) for r in reps[-5:])  # and the patient still gets there


def test_a_patient_with_no_voluntary_torque_is_fully_assisted() -> None:
    clock = VirtualClock()
    rig = active_virtual_rig(patient_glove(clock, 0.0), active_spec(repetitions=6))
    samples = rig.run(200.0)
    reps = repetitions(samples)
    assert len(reps) == 6 and rig.supervisor.state == "ok"
    for r in reps:
        assert r.initiated_by == "glove"
        np.testing.assert_allclose(r.level, 1.0)
        np.testing.assert_allclose(r.reached_rad, 1.0, atol=0.1)  # the glove alone got there
    assert samples[-1].active is not None and samples[-1].active.phase == "done"


def test_the_glove_vents_while_waiting_and_never_pulls_against_the_movement() -> None:
    clock = VirtualClock()
    rig = active_virtual_rig(patient_glove(clock, 0.04), active_spec(repetitions=4))
    samples = rig.run(120.0)
    phases = [s.active.phase for s in samples if s.active is not None]
    full = np.asarray(rig.trajectory.spec.full_kpa)
    release_start: dict[int, float] = {}
    for s, phase in zip(samples, phases, strict=True):
        if phase == "waiting":
            assert np.all(s.command_a_kpa == 0) and np.all(s.command_b_kpa == 0)
        if phase == "releasing":  # A only eases the grasp's ceiling down, never more
            assert s.active is not None and s.active.last is not None
            since = s.clock_s - release_start.setdefault(s.active.repetitions, s.clock_s)
            # The ceiling is set a period before the sample is stamped: allow that period.
            left = 1.0 - min_jerk((since - 0.011) / rig.trajectory.spec.movement_s)
            assert np.all(s.command_a_kpa <= s.active.last.level * full * left + 1e-9)
        if phase in ("moving", "holding"):
            assert np.all(s.command_b_kpa == 0)
            assert s.assistance is not None
            assert np.all(s.command_a_kpa <= s.assistance * full + 1e-9)


def test_the_glove_never_pushes_a_finger_beyond_its_range_or_the_chamber_limits() -> None:
    # A patient stronger than the PAM flexes past their recorded range by themselves: the
    # glove never adds to it (chamber A at 0 beyond the range), the hard limit vents and
    # latches, and nothing is commanded afterwards until a person resets.
    clock = VirtualClock()
    rig = active_virtual_rig(patient_glove(clock, 0.2), active_spec(target_rad=1.2, repetitions=3))
    events = rig.supervisor.events.subscribe(1000)
    samples = rig.run(30.0)
    lim = rig.limits
    flexion = np.asarray(lim.flexion_limit_rad)
    for s in samples:
        assert np.all(s.command_a_kpa <= lim.max_a_kpa) and np.all(s.command_b_kpa <= lim.max_b_kpa)
        assert np.all(s.command_a_kpa[s.measured_rad > flexion] == 0.0)
    assert "angle_hard_limit" in {e.alarm.value for e in events.drain()}
    faulted = [i for i, s in enumerate(samples) if s.safety_state == "faulted"]
    assert faulted and not any(samples[i].tracking for i in range(faulted[0], len(samples)))


def test_a_patient_pushing_against_the_glove_makes_that_finger_yield_not_fight() -> None:
    # From 8 s on the patient pushes back (extends when cued to close, flexes when cued to
    # open): each finger is vented within the rule's hold and named, and gets nothing until
    # the next movement; the repetitions pushed against are not successes.
    clock = VirtualClock()
    rig = active_virtual_rig(
        ResistingPatientGlove(clock, 0.04, after_s=8.0), active_spec(repetitions=2)
    )
    events = rig.supervisor.events.subscribe(1000)
    samples = rig.run(20.0)
    got = events.drain()
    resists = [e for e in got if e.alarm.value == "patient_resists"]
    assert {e.finger for e in resists} == {"thumb", "index", "middle", "ring", "little"}
    assert all("pushing against the glove" in e.message for e in resists)
    first = min(e.timestamp_s for e in resists)
    assert 8.0 <= first < 8.0 + 1.5
    assert not any(e.latched for e in got), [e.message for e in got if e.latched]
    for s in samples:
        if s.active is not None and s.clock_s > first + 0.02 and s.assistance is not None:
            vented = s.assistance == 0.0
            assert np.all(s.command_a_kpa[vented] == 0.0) and np.all(s.command_b_kpa[vented] == 0.0)
    reps = repetitions(samples)
    assert len(reps) == 2 and bool(np.all(reps[0].success)) and not np.any(reps[1].success)
    np.testing.assert_allclose(reps[1].next_level, reps[1].level)  # resisting is not lacking


@pytest.mark.parametrize("capacity", [0.05, 0.1])
def test_a_patient_closing_ahead_of_the_setpoint_is_not_taken_for_ringing(capacity: float) -> None:
    # A patient who closes the hand faster than the setpoint leads it (by 0.8 rad at
    # 0.1 N·m): the glove is vented meanwhile (chamber B may not pull against the grasp),
    # and the slow swing of that error once read as oscillation through the detector's
    # high-pass (at 0.1 N·m, 2 of 3 sessions faulted; at 0.05 N·m, the API's test once).
    for seed in range(3):
        clock = VirtualClock()
        spec = active_spec(repetitions=2, movement_s=2.0, hold_s=0.5)
        rig = active_virtual_rig(patient_glove(clock, capacity, seed), spec)
        samples = rig.run(12.0)
        assert rig.supervisor.state == "ok", (seed, rig.supervisor.fault)
        reps = repetitions(samples)
        assert len(reps) == 2 and all(r.initiated_by == "patient" for r in reps)
        lead = max(float(-s.error_rad.min()) for s in samples if s.tracking)
        assert lead > 3.0 * capacity, lead  # the patient did lead, far


def test_the_release_on_noisy_flex_sensors_is_not_taken_for_ringing() -> None:
    # Hands of the robustness family, whose flex sensors are up to three times noisier
    # than the twin's. The release's setpoint followed each reading up and down, and its
    # error carried the difference of two readings' noise: these three latched
    # "oscillation" (4-15 Hz, ±0.043 rad) in the release.
    rng = np.random.default_rng(0)
    hands = [varied_plant(PlantConfig.paper_twin(), rng) for _ in range(4)][1:]
    for k, plant in enumerate(hands, start=1):
        patient = SimulatedPatientConfig(flexion_capacity_n_m=0.05, fatigue_time_constant_s=1e5)
        glove = SimulatedGlove(SimulatedGloveConfig(patient=patient, seed=k), VirtualClock(), plant)
        spec = active_spec(repetitions=3, movement_s=2.0, hold_s=0.5)
        rig = active_virtual_rig(glove, spec)
        samples = rig.run(16.0)
        assert rig.supervisor.state == "ok", (k, rig.supervisor.fault)
        assert len(repetitions(samples)) == 3


@pytest.mark.parametrize("movement_s", [3.0, 2.0])
def test_moving_with_the_glove_never_counts_as_pushing_against_it(movement_s: float) -> None:
    # 2 s is the API's briskest movement: there a paralysed finger following the glove
    # lagged the pressures' static angle by up to 0.8 rad, past the rule's margin, while
    # it tracked its setpoint within 0.06 rad; 3 or 4 fingers were vented in 3 repetitions.
    for capacity in (0.0, 0.02, 0.05):
        for seed in range(2):
            clock = VirtualClock()
            spec = active_spec(repetitions=3, movement_s=movement_s)
            rig = active_virtual_rig(patient_glove(clock, capacity, seed), spec)
            events = rig.supervisor.events.subscribe(1000)
            rig.run(4.0 + 3 * (2 * movement_s + 2.0))
            resists = [e.message for e in events.drain() if e.alarm.value == "patient_resists"]
            assert not resists, (capacity, seed, resists)


def test_the_patients_first_wait_starts_with_the_loop_not_when_the_plan_was_built() -> None:
    # Between building the plan and the loop's first period, the loop process warms up:
    # seconds on a cold compile cache. The patient still gets the whole wait to start.
    firsts = []
    for warm_up_s in (0.0, 20.0):
        clock = VirtualClock()
        rig = active_virtual_rig(patient_glove(clock, 0.04), active_spec(repetitions=1))
        clock.advance(warm_up_s)
        reps = repetitions(rig.run(30.0))
        assert len(reps) == 1 and rig.supervisor.state == "ok"
        firsts.append(reps[0])
    assert [r.initiated_by for r in firsts] == ["patient", "patient"]
    assert firsts[1].t_s == pytest.approx(firsts[0].t_s, abs=0.05)

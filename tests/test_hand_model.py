"""The start-up identification of the patient's hand (pamcore.hand_model,
hardware.hand_identification; issue 12 part 4): recovered from twins whose values it is
not told, through the safety supervisor on the simulated glove, and what it buys."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from hardware.broadcast import Subscription
from hardware.hand_identification import StartupIdentification
from hardware.loop import LoopSample
from hardware.supervised import virtual_rig
from pamcore.controllers import ControllerSetup, make_controller
from pamcore.exceptions import ParameterError
from pamcore.hand_model import (
    PROTOCOL_S,
    HandModel,
    nominal_stiffness,
    startup_schedule,
    with_hand_model,
)
from pamcore.plant import pam_model
from pamcore.plant_config import FingerPlantConfig, PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory

DT = 0.01
PEAK = np.full(5, 0.8)
SHORT = [0, 4]  # thumb and little: the 80 mm PAMs


def _plant(
    base: PlantConfig,
    stiffness: float,
    spastic: float = 1.0,
    spastic_threshold: float | None = None,
) -> PlantConfig:
    def vary(f: FingerPlantConfig) -> FingerPlantConfig:
        update = {
            "finger_flexion_stiffness_n_m_rad": f.finger_flexion_stiffness_n_m_rad * stiffness,
            "finger_extension_stiffness_n_m_rad": f.finger_extension_stiffness_n_m_rad * stiffness,
            "spastic_gain_n_m_s_rad": f.spastic_gain_n_m_s_rad * spastic,
        }
        if spastic_threshold is not None:
            update["spastic_threshold_rad_s"] = spastic_threshold
        return f.model_copy(update=update)

    return PlantConfig(base.rig, tuple(vary(f) for f in base.fingers), "varied")


class _Samples(Subscription[LoopSample]):
    def __init__(self) -> None:
        super().__init__(1)
        self.rows: list[LoopSample] = []

    def put(self, item: LoopSample) -> None:
        self.rows.append(item)


@dataclass
class _Session:
    samples: list[LoopSample]
    hand: HandModel | None
    alarms: list[str]

    def tracking(self, name: str) -> np.ndarray:
        return np.array([getattr(s, name) for s in self.samples if s.tracking])


def _session(
    plant: PlantConfig,
    identify: bool,
    seconds: float = 45.0,
    period_s: float = 15.0,
    fingers: np.ndarray = PEAK,
) -> _Session:
    """A passive session on the virtual rig, with or without the start-up identification."""
    traj = PassiveTrajectory(peak_rad=fingers, period_s=period_s)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, DT))
    found: list[HandModel] = []
    startup = None
    if identify:
        schedule = startup_schedule(setup.model, 0.5 * fingers, DT)
        startup = StartupIdentification(
            schedule,
            setup.model,
            lambda h: make_controller("pamdash", with_hand_model(setup, h)),
            found.append,
        )
    rig = virtual_rig(make_controller("pamdash", setup), traj, period_s=DT, plant=plant, seed=1)
    rig.loop.startup = startup
    rec = _Samples()
    rig.loop.samples.attach(rec)
    rig.loop.warm_up()
    rig.loop.run(seconds)
    alarms = [f"{e.alarm.value}: {e.message}" for e in rig.supervisor.history]
    return _Session(rec.rows, found[0] if found else None, alarms)


@pytest.mark.parametrize("stiffness", [0.5, 2.5])
def test_identification_recovers_the_hand_it_is_not_told(
    paper_twin: PlantConfig, stiffness: float
) -> None:
    plant = _plant(paper_twin, stiffness)
    s = _session(plant, identify=True, seconds=1.0)
    hand = s.hand
    assert hand is not None and all(hand.determined), hand
    true_k = np.array([f.finger_flexion_stiffness_n_m_rad for f in plant.fingers])
    true_h = np.array([f.hysteresis_torque_n_m for f in plant.fingers])
    # Hysteresis (elastomer plus the valve's dead band, which reads as it): within 30 %.
    assert np.all(np.abs(hand.hysteresis_n_m / true_h - 1.0) < 0.3), hand.hysteresis_n_m
    # The fitted stiffness is what the controller's own PAM model needs (its error joins
    # the finger's), so against the paper twin's fit the change is the hand's change: the
    # model's error cancels, on every finger, within 15 % of the change.
    base = _session(paper_twin, identify=True, seconds=1.0).hand
    assert base is not None
    change = hand.flexion_stiffness_n_m_rad - base.flexion_stiffness_n_m_rad
    true_change = true_k - np.array(
        [f.finger_flexion_stiffness_n_m_rad for f in paper_twin.fingers]
    )
    assert np.all(np.abs(change - true_change) <= 0.15 * np.abs(true_change)), (change, true_change)
    assert np.all(hand.residual_rad < 0.03), hand.residual_rad


def test_the_protocol_stays_small_short_and_inside_the_prescription(
    paper_twin: PlantConfig,
) -> None:
    s = _session(paper_twin, identify=True, seconds=2.0)
    identifying = [x for x in s.samples if not x.tracking]
    assert len(identifying) == round(PROTOCOL_S / DT) and PROTOCOL_S <= 20.0
    angles = np.array([x.measured_rad for x in identifying])
    pressures = np.array([x.command_a_kpa for x in identifying])
    assert np.all(angles.max(axis=0) < PEAK), angles.max(axis=0)
    assert pressures.max() < 100.0  # small steps, far below the 180 kPa cap
    # The trajectory's clock stood still: tracking starts at its beginning, at rest.
    first = next(x for x in s.samples if x.tracking)
    assert np.allclose(first.desired_rad, 0.0, atol=1e-6)
    assert not s.alarms, s.alarms


def test_identification_helps_a_stiff_hand_and_costs_a_nominal_one_nothing(
    paper_twin: PlantConfig,
) -> None:
    for stiffness, gain in ((1.0, 0.9), (3.0, 0.8)):
        plant = _plant(paper_twin, stiffness)
        err = {}
        for identify in (False, True):
            s = _session(plant, identify)
            e = s.tracking("error_rad")
            err[identify] = np.sqrt(np.mean(e * e, axis=0))
            assert not s.alarms, s.alarms
        # Not worse on average, nor on any finger beyond 15 % (the seed's noise: the
        # protocol shifts the session's draws); on the stiff hand the short PAMs, whose
        # finger is most of their load, gain at least 20 %.
        assert err[True].mean() <= err[False].mean() and np.all(err[True] <= 1.15 * err[False]), err
        assert np.all(err[True][SHORT] <= gain * err[False][SHORT]) or stiffness == 1.0, err


def test_a_spastic_hand_still_stays_inside_the_prescription(paper_twin: PlantConfig) -> None:
    # Spasticity raised tenfold, felt from 0.1 rad/s: a 6 s cycle extends faster than that.
    plant = _plant(paper_twin, 1.0, spastic=10.0, spastic_threshold=0.1)
    s = _session(plant, identify=True, seconds=36.0, period_s=6.0)
    measured = s.tracking("measured_rad")
    assert not s.alarms, s.alarms
    assert np.all(measured.max(axis=0) - PEAK <= 0.05), measured.max(axis=0) - PEAK
    assert np.all(-measured.min(axis=0) <= 0.05), measured.min(axis=0)


def test_a_finger_outside_the_session_is_left_at_rest_and_not_determined(
    paper_twin: PlantConfig,
) -> None:
    peak = PEAK.copy()
    peak[2] = 0.0  # the middle finger is not trained
    s = _session(paper_twin, identify=True, seconds=1.0, fingers=peak)
    assert s.hand is not None
    assert not s.hand.determined[2] and "not driven" in s.hand.note[2]
    assert all(s.hand.determined[i] for i in (0, 1, 3, 4))
    pressures = np.array([x.command_a_kpa[2] for x in s.samples if not x.tracking])
    assert pressures.max() <= 0.5 + 1e-9  # its bias only


def test_a_stored_hand_reads_back_and_a_broken_one_is_refused(paper_twin: PlantConfig) -> None:
    hand = _session(paper_twin, identify=True, seconds=0.5).hand
    assert hand is not None
    back = HandModel.from_json(hand.to_json(), "session 7")
    assert back.source == "session 7"
    assert np.allclose(back.flexion_stiffness_n_m_rad, hand.flexion_stiffness_n_m_rad, atol=1e-6)
    setup = ControllerSetup(pam_model(paper_twin), desired_samples(PassiveTrajectory(), DT))
    merged = with_hand_model(setup, back)
    assert merged.finger_stiffness_n_m_rad is not None
    assert np.allclose(merged.finger_stiffness_n_m_rad, back.flexion_stiffness_n_m_rad)
    broken = hand.to_json()
    broken["fingers"]["index"]["flexion_stiffness_n_m_rad"] = -1.0
    with pytest.raises(ParameterError, match="non-physical"):
        HandModel.from_json(broken, "session 8")
    del broken["fingers"]["ring"]
    with pytest.raises(ParameterError, match="unreadable"):
        HandModel.from_json(broken, "session 8")
    assert nominal_stiffness(setup.model).shape == (5,)


def test_a_pause_during_identification_starts_it_over(paper_twin: PlantConfig) -> None:
    traj = PassiveTrajectory(peak_rad=PEAK, period_s=15.0)
    setup = ControllerSetup(pam_model(paper_twin), desired_samples(traj, DT))
    found: list[HandModel] = []
    startup = StartupIdentification(
        startup_schedule(setup.model, 0.5 * PEAK, DT),
        setup.model,
        lambda h: make_controller("pamdash", with_hand_model(setup, h)),
        found.append,
    )
    rig = virtual_rig(make_controller("pamdash", setup), traj, period_s=DT, plant=paper_twin)
    rig.loop.startup = startup
    for k in range(500):
        rig.loop.tick(k)
    assert 0.3 < startup.progress < 0.5
    rig.loop.pause()
    rig.loop.tick(500)
    rig.loop.resume()
    assert startup.progress == 0.0 and not found
    for k in range(501, 501 + startup.periods):
        rig.loop.tick(k)
    assert found and startup.done

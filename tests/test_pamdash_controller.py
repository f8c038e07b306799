"""pamdash's controller on the paper twin: the goals of docs/control.md, against the paper's RBFNNO.

Passive protocol (1.2 rad, 25 s cycle) and the paper sine, 2000 s at dt 0.01 s; the stable
window is the passive protocol's last 10 cycles, the sine's last 20 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pamcore.controllers import DEFAULT_CONTROLLER, ChamberLimits, ControllerSetup, make_controller
from pamcore.controllers.pamdash import (
    DAMP,
    HYST,
    INTEGRAL,
    PamdashSettings,
    alpha_beta_gains,
    make_pamdash,
)
from pamcore.controllers.settings import controller_settings
from pamcore.exceptions import ParameterError
from pamcore.metrics import high_passed_rms
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.plant_config import PlantConfig
from pamcore.robustness import robustness, run_on_plant
from pamcore.simulation import TrackingRun, simulate
from pamcore.tracking import TrackingExperiment
from pamcore.trajectories import PassiveTrajectory

DT_S = 0.01


def _stable(run: TrackingRun, window_s: float) -> np.ndarray:
    return np.asarray(run.t_s > run.t_s[-1] - window_s)


def _rmse(run: TrackingRun, window_s: float) -> np.ndarray:
    err = (run.desired_rad - run.measured_rad)[_stable(run, window_s)]
    return np.asarray(np.sqrt(np.mean(err * err, axis=0)))


@pytest.fixture(scope="module")
def passive(paper_twin: PlantConfig) -> dict[str, TrackingRun]:
    return {
        c: TrackingExperiment(c, paper_twin, "passive", 2000.0, DT_S).run()
        for c in ("pamdash", "rbfnno")
    }


def test_pamdash_is_the_products_default() -> None:
    assert DEFAULT_CONTROLLER == "pamdash"


@pytest.mark.slow
@pytest.mark.xdist_group("pamdash_passive")
def test_passive_protocol_tracks_within_0_05_rad_and_beats_rbfnno(
    passive: dict[str, TrackingRun],
) -> None:
    ours, paper = passive["pamdash"], passive["rbfnno"]
    assert np.all(_rmse(ours, 250.0) <= 0.05)
    stable = _stable(ours, 250.0)
    mean_ours = np.abs((ours.desired_rad - ours.measured_rad)[stable]).mean(axis=0)
    mean_paper = np.abs((paper.desired_rad - paper.measured_rad)[stable]).mean(axis=0)
    assert np.all(mean_ours < mean_paper), dict(zip(FINGERS, mean_ours / mean_paper, strict=True))


@pytest.mark.slow
@pytest.mark.xdist_group("pamdash_passive")
def test_passive_protocol_never_goes_beyond_the_prescription(
    passive: dict[str, TrackingRun],
) -> None:
    """The finger (the twin's true angle) stays within 0.05 rad of the trajectory's peak and
    rest over the whole run, start included."""
    run = passive["pamdash"]
    above = (run.true_angle_rad - run.desired_rad.max(axis=0)).max(axis=0)
    below = (run.desired_rad.min(axis=0) - run.true_angle_rad).max(axis=0)
    assert np.all(above <= 0.05) and np.all(below <= 0.05)


@pytest.mark.slow
@pytest.mark.xdist_group("pamdash_passive")
def test_passive_protocol_has_no_limit_cycle(passive: dict[str, TrackingRun]) -> None:
    run = passive["pamdash"]
    stable = _stable(run, 250.0)
    assert np.all(high_passed_rms((run.desired_rad - run.measured_rad)[stable], DT_S) <= 0.03)
    assert np.all(high_passed_rms(run.pressure_cmd_kpa[stable, :, 0], DT_S) <= 10.0)


def test_paper_sine_tracks_within_0_05_rad(paper_twin: PlantConfig) -> None:
    run = TrackingExperiment("pamdash", paper_twin, "paper-sine", 400.0, DT_S).run()
    assert np.all(_rmse(run, 20.0) <= 0.05)


def test_adaptation_stays_in_its_bounds_when_the_chamber_saturates(
    paper_twin: PlantConfig, passive_setup: ControllerSetup
) -> None:
    """A prescription the PAM cannot reach (chamber A capped at 20 kPa) keeps the command at
    its limit: the integral stays within its bound and the estimates within theirs."""
    setup = ControllerSetup(
        passive_setup.model,
        passive_setup.desired_samples,
        limits=ChamberLimits(max_a_kpa=20.0),
    )
    settings = PamdashSettings()
    controller = make_pamdash(setup, settings)
    run = simulate(controller, paper_twin, PassiveTrajectory(), 300.0, DT_S)
    assert run.pressure_cmd_kpa[:, :, 0].max() <= 20.0 + 1e-9
    state = controller.state
    assert np.all(np.abs(state[:, INTEGRAL]) <= settings.i_limit_kpa + 1e-9)
    assert np.all((state[:, HYST] >= 0.0) & (state[:, HYST] <= settings.hysteresis_bound_n_m))
    assert np.all((state[:, DAMP] >= 0.0) & (state[:, DAMP] <= settings.damping_bound_n_m_s_rad))


def test_a_nan_reading_vents_that_finger_and_keeps_its_learnt_state(
    passive_setup: ControllerSetup,
) -> None:
    controller = make_controller("pamdash", passive_setup)
    zeros = np.zeros(N_FINGERS)
    theta = np.full(N_FINGERS, 0.3)
    for _ in range(50):
        controller.step(theta, zeros, np.full(N_FINGERS, 0.5), zeros, zeros, DT_S)
    before = controller.state.copy()
    theta[2] = math.nan
    pa, pb = controller.step(theta, zeros, np.full(N_FINGERS, 0.5), zeros, zeros, DT_S)
    assert pa[2] == 0.0 and pb[2] == 0.0
    np.testing.assert_array_equal(controller.state[2], before[2])
    assert pa[0] > 0.0


def test_observer_gains_are_the_steady_state_kalman_gains() -> None:
    """α-β from Kalata's index: for λ → 0 the filter trusts its model, for λ large the sensor."""
    slow = alpha_beta_gains(1e-6)
    fast = alpha_beta_gains(100.0)
    assert 0.0 < slow[0] < 0.01 and 0.0 < slow[1] < slow[0]
    assert fast[0] > 0.95 and 0.0 < fast[1] <= 2.0


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"gain": 1.0}, "gain"),
        ({"kp": -1.0}, "kp"),
        ({"ki": math.nan}, "ki"),
        ({"rate_kpa_s": 0}, "rate_kpa_s"),
    ],
)
def test_bad_settings_name_the_setting(overrides: dict[str, float], field: str) -> None:
    with pytest.raises(ParameterError, match=field):
        controller_settings("pamdash", overrides)


@pytest.mark.slow
def test_robust_on_a_family_of_hands_it_was_not_tuned_on() -> None:
    """A small seeded family (the full 200-plant figures are the benchmark's, docs/results.md):
    no finger rings on any plant."""
    result = robustness("pamdash", 6, seed=3)
    assert result["hand_model"] == "identify"  # as a session starts
    fingers = result["fingers"]
    assert isinstance(fingers, dict)
    for name in FINGERS:
        assert fingers[name]["limit_cycle_fraction"] == 0.0
        assert fingers[name]["max_overshoot_rad"] <= 0.05


def test_identifying_the_hand_first_makes_a_stiff_thumb_track_as_the_twins() -> None:
    """The thumb 2.8 times as stiff as the twin's (the robustness family's worst): from
    the nominal model the feed-forward falls short by the difference, and the error grows
    with it; after the start-up identification a session runs, it tracks as on the twin."""
    twin = PlantConfig.paper_twin()
    thumb = twin.fingers[0]
    stiff = thumb.model_copy(
        update={
            "finger_flexion_stiffness_n_m_rad": 2.8 * thumb.finger_flexion_stiffness_n_m_rad,
            "finger_extension_stiffness_n_m_rad": 2.8 * thumb.finger_extension_stiffness_n_m_rad,
        }
    )
    plant = PlantConfig(twin.rig, (stiff, *twin.fingers[1:]), "stiff thumb")
    on_twin = run_on_plant("pamdash", twin, seed=0).rmse_rad[0]
    nominal = run_on_plant("pamdash", plant, seed=0, hand_model="nominal").rmse_rad[0]
    identified = run_on_plant("pamdash", plant, seed=0, hand_model="identify").rmse_rad[0]
    assert nominal > 2.0 * on_twin
    assert identified <= 1.2 * on_twin


def test_robustness_refuses_an_empty_family() -> None:
    with pytest.raises(ParameterError, match="plants"):
        robustness("pamdash", 0)

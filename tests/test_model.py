"""The Lagrangian model and its calibration to the paper's static measurements."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from pamcore.calibration import calibrate_finger_load
from pamcore.model import calibrate_free_pam, derive_coefficients, solve_static_angle, static_angle
from pamcore.parameters import (
    DRAGON_SKIN_30,
    FINGERS,
    PAM_120MM,
    table2_arrays,
)
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig

TOLERANCE_DEG = 3.0


def test_coefficients_follow_geometry() -> None:
    c = derive_coefficients(PAM_120MM, DRAGON_SKIN_30)
    assert c.k1_n_m > c.k2_n_m > 0.0  # the cavity removes a part of the body's stiffness
    # Eq. (14) with the radius held: kp = π r² e, here with Table 1's 1.75 mm and 3.5 mm.
    assert math.isclose(c.kp_a_m3, math.pi * 0.00175**2 * 0.0035)
    # A shorter PAM is stiffer (k ∝ 1/L).
    short = derive_coefficients(
        PAM_120MM.__class__(**{**PAM_120MM.__dict__, "length_m": 0.1}), DRAGON_SKIN_30
    )
    assert math.isclose(short.k1_n_m, c.k1_n_m * 1.2)


def test_free_pam_reaches_section_4_2_targets(paper_twin: PlantConfig) -> None:
    model = pam_model(paper_twin.with_fingers())
    index = FINGERS.index("index")
    flex = np.degrees(static_angle(model, 180.0, 0.0))[index]
    ext = np.degrees(static_angle(model, 0.0, 60.0))[index]
    assert abs(flex - 125.0) <= TOLERANCE_DEG
    assert abs(ext - (-50.0)) <= TOLERANCE_DEG


def test_worn_pams_reach_table2_on_the_inflating_branch(paper_twin: PlantConfig) -> None:
    """At full pressure the finger settles where the moment, less the hysteresis torque
    that opposes the motion and half the valve's dead band, meets PAM and finger."""
    model = pam_model(paper_twin)
    hyst = paper_twin.column("hysteresis_torque_n_m")
    band = 0.5 * paper_twin.column("valve_deadband_kpa")
    k_flex = paper_twin.column("finger_flexion_stiffness_n_m_rad")
    k_ext = paper_twin.column("finger_extension_stiffness_n_m_rad")
    flex = solve_static_angle(
        model.linear_stiffness_n_m_rad + k_flex,
        model.cubic_stiffness_n_m_rad2,
        model.torque_a_n_m_per_kpa * (180.0 - band) - hyst,
    )
    ext = solve_static_angle(
        model.linear_stiffness_n_m_rad + k_ext,
        model.cubic_stiffness_n_m_rad2,
        -model.torque_b_n_m_per_kpa * (60.0 - band) + hyst,
    )
    t2_flex, t2_ext = table2_arrays()
    np.testing.assert_allclose(np.degrees(flex), np.degrees(t2_flex), atol=TOLERANCE_DEG)
    np.testing.assert_allclose(np.degrees(-ext), np.degrees(t2_ext), atol=TOLERANCE_DEG)


def test_paper_twin_file_holds_the_calibrated_numbers(paper_twin: PlantConfig) -> None:
    """The shipped TOML is what the closed-form calibrations compute, not a stale copy."""
    cal = calibrate_free_pam()
    np.testing.assert_allclose(paper_twin.column("pressure_gain"), cal.pressure_gain, rtol=1e-5)
    np.testing.assert_allclose(paper_twin.column("stiffness_scale"), cal.stiffness_scale, rtol=1e-5)
    np.testing.assert_allclose(paper_twin.column("extension_gain"), cal.extension_gain, rtol=1e-5)
    load = calibrate_finger_load(
        pam_model(paper_twin),
        hysteresis_n_m=paper_twin.column("hysteresis_torque_n_m"),
        valve_deadband_kpa=paper_twin.column("valve_deadband_kpa"),
    )
    np.testing.assert_allclose(
        paper_twin.column("finger_flexion_stiffness_n_m_rad"),
        load.flexion_stiffness_n_m_rad,
        rtol=1e-4,
    )
    np.testing.assert_allclose(
        paper_twin.column("finger_extension_stiffness_n_m_rad"),
        load.extension_stiffness_n_m_rad,
        rtol=1e-4,
    )


@given(
    p1=st.floats(0.0, 180.0),
    p2=st.floats(0.0, 180.0),
    pb=st.floats(0.0, 60.0),
)
def test_static_model_is_monotonic_in_pressure(p1: float, p2: float, pb: float) -> None:
    model = pam_model(PlantConfig.paper_twin())
    lo, hi = sorted((p1, p2))
    a_lo = static_angle(model, lo, pb)
    a_hi = static_angle(model, hi, pb)
    assert np.all(a_hi >= a_lo)
    b_lo = static_angle(model, pb, lo * 60.0 / 180.0)
    b_hi = static_angle(model, pb, hi * 60.0 / 180.0)
    assert np.all(b_hi <= b_lo)


def test_inverse_of_static_model() -> None:
    model = pam_model(PlantConfig.paper_twin())
    theta = np.linspace(0.1, 1.5, 5)
    pressure = model.restoring_torque(theta) / model.torque_a_n_m_per_kpa
    np.testing.assert_allclose(static_angle(model, pressure, 0.0), theta, rtol=1e-9)


def test_eq21_acceleration_is_zero_at_static_equilibrium() -> None:
    model = pam_model(PlantConfig.paper_twin())
    theta = static_angle(model, 90.0, 0.0)
    np.testing.assert_allclose(model.acceleration(theta, 0.0, 90.0, 0.0), 0.0, atol=1e-9)

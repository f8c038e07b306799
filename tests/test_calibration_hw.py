"""Flex-sensor calibration and the range-of-motion routine, on the simulated glove."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from hardware.calibration import FingerFlexCalibration, FlexCalibration, RangeOfMotion
from hardware.clock import VirtualClock
from hardware.config import SimulatedGloveConfig
from hardware.drivers.simulated import SimulatedGlove
from hardware.range_of_motion import measure_range_of_motion, measurement_limits
from hardware.safety import SafetyLimits, SafetySupervisor
from pamcore.parameters import table2_arrays


def test_two_point_calibration_is_exact_at_its_points_and_inverts() -> None:
    cal = FingerFlexCalibration.fit(np.array([812.0, 2710.0]), np.array([0.0, np.radians(90)]))
    np.testing.assert_allclose(
        cal.angle(np.array([812.0, 2710.0])), [0.0, np.radians(90)], atol=1e-9
    )
    assert cal.raw(np.radians(45)) == pytest.approx((812.0 + 2710.0) / 2, rel=1e-3)


def test_polynomial_calibration_fits_a_curved_sensor() -> None:
    raw = np.linspace(800, 3000, 12)
    angle = 1e-3 * (raw - 800) + 1e-7 * (raw - 800) ** 2
    cal = FingerFlexCalibration.fit(raw, angle, degree=2)
    np.testing.assert_allclose(cal.angle(raw), angle, atol=1e-9)


def test_non_monotonic_calibration_is_refused() -> None:
    with pytest.raises(ValidationError, match="monotonic"):
        FingerFlexCalibration(coefficients=[0.0, 1.0, -1.0], raw_min=0.0, raw_max=1.0)


def test_calibration_is_plain_json_data() -> None:
    cal = FlexCalibration.linear()
    again = FlexCalibration.model_validate_json(cal.model_dump_json())
    assert again == cal
    raw = np.array([f.raw(0.3) for f in cal.fingers])
    np.testing.assert_allclose(cal.angles(raw), 0.3, atol=1e-3)
    raw[2] = 1e6  # far off the calibrated range: implausible, not extrapolated
    assert np.isnan(cal.angles(raw)[2])


def test_range_of_motion_measured_on_the_twin() -> None:
    """The 120 mm PAMs reach Table 2 on a slow ramp; the short PAMs fall short of it on
    the twin, whose wide hysteresis on those fingers is a known departure (docs/results.md)."""
    clock = VirtualClock()
    glove = SimulatedGlove(SimulatedGloveConfig(), clock)
    glove.connect()
    supervisor = SafetySupervisor(glove, measurement_limits(SafetyLimits()), clock)
    rom = measure_range_of_motion(glove, supervisor, clock)
    assert not supervisor.faulted
    flex, ext = table2_arrays()
    long_pams = [1, 2, 3]
    np.testing.assert_allclose(
        np.array(rom.flexion_rad)[long_pams], flex[long_pams], atol=np.radians(3)
    )
    np.testing.assert_allclose(
        np.array(rom.extension_rad)[long_pams], ext[long_pams], atol=np.radians(3)
    )
    assert np.all(np.array(rom.flexion_rad) <= flex + np.radians(3))
    assert set(rom.as_dict()) == {"thumb", "index", "middle", "ring", "little"}
    a, b = glove.commanded_kpa
    assert not a.any() and not b.any()  # vented at the end


def test_range_of_motion_record_validates() -> None:
    with pytest.raises(ValidationError):
        RangeOfMotion(flexion_rad=[3.0] * 5, extension_rad=[0.1] * 5)

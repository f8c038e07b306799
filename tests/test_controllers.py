"""Every controller: commands stay within the chamber limits, NaN gives the safe command."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pamcore.controllers import CONTROLLERS, ControllerSetup, make_controller
from pamcore.controllers.base import ChamberLimits, Controller, split_command
from pamcore.exceptions import ParameterError
from pamcore.parameters import N_FINGERS

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
STATE = st.lists(
    st.one_of(st.floats(-10.0, 10.0), ANY_FLOAT), min_size=N_FINGERS, max_size=N_FINGERS
)


@pytest.fixture(scope="module", params=sorted(CONTROLLERS))
def controller(request: pytest.FixtureRequest, sine_setup: ControllerSetup) -> Controller:
    return make_controller(request.param, sine_setup)


def _arrays(*values: list[float]) -> list[np.ndarray]:
    return [np.array(v, dtype=np.float64) for v in values]


@settings(max_examples=150, deadline=None)
@given(theta=STATE, omega=STATE, yd=STATE, yd_dot=STATE, yd_ddot=STATE, steps=st.integers(1, 5))
def test_commands_never_leave_the_chamber_limits(
    controller: Controller,
    theta: list[float],
    omega: list[float],
    yd: list[float],
    yd_dot: list[float],
    yd_ddot: list[float],
    steps: int,
) -> None:
    args = _arrays(theta, omega, yd, yd_dot, yd_ddot)
    for _ in range(steps):
        pa, pb = controller.step(args[0], args[1], args[2], args[3], args[4], 0.01)
        assert np.all(np.isfinite(pa)) and np.all(np.isfinite(pb))
        assert np.all((pa >= 0.0) & (pa <= 180.0))
        assert np.all((pb >= 0.0) & (pb <= 60.0))
    finite = np.all(np.isfinite(np.stack(args)), axis=0)
    assert np.all(pa[~finite] == 0.0) and np.all(pb[~finite] == 0.0)


def test_nan_measurement_vents_that_finger_and_keeps_its_learning(controller: Controller) -> None:
    controller.reset()
    theta = np.full(N_FINGERS, 0.3)
    zeros = np.zeros(N_FINGERS)
    for _ in range(20):
        controller.step(theta, zeros, np.full(N_FINGERS, 0.5), zeros, zeros, 0.01)
    before = controller.state.copy()
    theta[2] = math.nan
    pa, pb = controller.step(theta, zeros, np.full(N_FINGERS, 0.5), zeros, zeros, 0.01)
    assert pa[2] == 0.0 and pb[2] == 0.0
    np.testing.assert_array_equal(controller.state[2], before[2])
    assert np.all(pa[[0, 1, 3, 4]] > 0.0)  # the others keep flexing towards 0.5 rad


def test_non_positive_dt_vents_everything(controller: Controller) -> None:
    zeros = np.zeros(N_FINGERS)
    for dt in (0.0, -0.01, math.nan):
        pa, pb = controller.step(zeros, zeros, np.full(N_FINGERS, 1.0), zeros, zeros, dt)
        assert np.all(pa == 0.0) and np.all(pb == 0.0)


@given(u=st.floats(-1e6, 1e6), bias=st.floats(0.0, 5.0))
def test_split_sends_flexion_to_a_and_extension_to_b(u: float, bias: float) -> None:
    limits = ChamberLimits(bias_kpa=bias)
    split = np.tile([limits.max_a_kpa, limits.max_b_kpa, limits.bias_kpa, 1.2], (N_FINGERS, 1))
    cmd = np.zeros((N_FINGERS, 2))
    cmd[:, 0] = u
    pa = np.zeros(N_FINGERS)
    pb = np.zeros(N_FINGERS)
    split_command(split, np.ones(N_FINGERS, dtype=np.bool_), cmd, pa, pb)
    # Without co-contraction, at most one chamber is above the bias.
    assert np.all(np.minimum(pa, pb) <= bias + 1e-12)
    if u > 0:
        assert np.all(pa >= pb)
    if u < 0:
        assert np.all(pb >= pa)


def test_split_co_contraction_raises_both() -> None:
    split = np.tile([180.0, 60.0, 0.5, 1.2], (N_FINGERS, 1))
    cmd = np.zeros((N_FINGERS, 2))
    cmd[:, 1] = 20.0
    pa = np.zeros(N_FINGERS)
    pb = np.zeros(N_FINGERS)
    split_command(split, np.ones(N_FINGERS, dtype=np.bool_), cmd, pa, pb)
    np.testing.assert_allclose(pa, 20.5)
    np.testing.assert_allclose(pb, 0.5 + 20.0 * 1.2)


def test_unknown_controller_names_the_allowed(sine_setup: ControllerSetup) -> None:
    with pytest.raises(KeyError, match="allowed: rbfnno"):
        make_controller("lqr", sine_setup)


def test_bad_node_count_is_refused(sine_setup: ControllerSetup) -> None:
    with pytest.raises(ParameterError, match="nodes"):
        ControllerSetup(sine_setup.model, sine_setup.desired_samples, nodes=0)

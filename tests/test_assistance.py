"""The assist-as-needed law (pamcore.assistance)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pamcore.assistance import AssistanceLaw, shortfall
from pamcore.exceptions import ParameterError


def test_success_decays_the_level_by_the_forgetting_factor() -> None:
    law = AssistanceLaw(forgetting=0.8)
    level = law.start()
    for _ in range(3):
        level = law.next_level(level, np.full(5, 0.05))  # within the success band
    np.testing.assert_allclose(level, 0.8**3)


def test_failure_raises_it_and_one_is_the_ceiling() -> None:
    law = AssistanceLaw(forgetting=0.85, error_gain=1.5, tolerance=0.1)
    np.testing.assert_allclose(law.next_level(np.full(5, 0.2), np.full(5, 0.4)), 0.17 + 0.45)
    np.testing.assert_allclose(law.next_level(np.full(5, 0.9), np.full(5, 1.0)), 1.0)


def test_fingers_are_independent() -> None:
    law = AssistanceLaw()
    out = law.next_level(np.full(5, 0.5), np.array([0.0, 1.0, 0.0, 0.5, 0.1]))
    assert out[0] < 0.5 < out[1] and out[3] > out[0] and out[4] == pytest.approx(out[0])


def test_steady_state_is_the_documented_one() -> None:
    # A patient who lacks (1 - tau) of the movement, the glove's share giving a of it.
    law = AssistanceLaw()
    for tau in (0.0, 0.3):
        level = np.ones(5)
        for _ in range(200):
            level = law.next_level(level, np.clip(1.0 - tau - level, 0.0, 1.0))
        f, g = law.forgetting, law.error_gain
        np.testing.assert_allclose(level, g * (1 - tau - law.tolerance) / (1 - f + g), rtol=1e-6)
        if tau == 0.0:
            assert level[0] == pytest.approx(0.84, abs=0.005)  # as the docstring says


def test_a_gain_that_would_never_settle_is_refused() -> None:
    with pytest.raises(ParameterError, match="error_gain"):
        AssistanceLaw(forgetting=0.9, error_gain=1.9)


@given(
    st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),
    st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),
)
def test_the_level_stays_in_its_bounds(level: list[float], short: list[float]) -> None:
    out = AssistanceLaw(floor=0.1).next_level(np.array(level), np.array(short))
    assert np.all((out >= 0.1) & (out <= 1.0))


def test_shortfall_is_the_missing_fraction_of_the_movement() -> None:
    start = np.zeros(5)
    target = np.array([1.0, 1.0, 1.0, 0.0, 1.0])
    reached = np.array([1.2, 0.75, -0.1, 0.3, np.nan])
    np.testing.assert_allclose(shortfall(reached, start, target), [0.0, 0.25, 1.0, 0.0, 0.0])


def test_bad_parameters_are_named() -> None:
    with pytest.raises(ParameterError, match="forgetting"):
        AssistanceLaw(forgetting=1.0)
    with pytest.raises(ParameterError, match="initial"):
        AssistanceLaw(floor=0.5, initial=0.2)

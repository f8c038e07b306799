"""Safety events as a therapist reads them: the edge and the angle, in degrees."""

from __future__ import annotations

import numpy as np

from backend.sessions.runner import _readable
from hardware.loop import LoopSample
from hardware.safety import Alarm, Priority, SafetyEvent


def _sample(clock_s: float, index_rad: float) -> LoopSample:
    angles = np.array([0.1, index_rad, 0.2, 0.3, 0.4])
    zeros = np.zeros(5)
    return LoopSample(
        sequence=0,
        t_s=clock_s,
        desired_rad=angles,
        measured_rad=angles,
        error_rad=zeros,
        command_a_kpa=zeros,
        command_b_kpa=zeros,
        pressure_kpa=np.zeros((5, 2)),
        safety_state="ok",
        late_s=0.0,
        clock_s=clock_s,
        tracking=True,
    )


def _soft_limit(at_s: float) -> SafetyEvent:
    return SafetyEvent(
        at_s,
        Alarm.ANGLE_SOFT_LIMIT,
        Priority.LOW,
        "index: at the edge of its range, holding",
        "index",
    )


def test_a_soft_limit_names_the_edge_and_the_angle_of_the_sample_of_its_moment() -> None:
    samples = [_sample(10.00, 1.0), _sample(10.01, 1.4835), _sample(10.02, 1.2)]
    assert _readable(_soft_limit(10.011), samples) == (
        "index: at the flexion edge of its range (85.0°), holding"
    )
    assert _readable(_soft_limit(5.0), [_sample(5.0, -0.2)]) == (
        "index: at the extension edge of its range (-11.5°), holding"
    )


def test_other_events_and_missing_readings_keep_the_supervisors_words() -> None:
    event = _soft_limit(1.0)
    assert _readable(event, []) == event.message
    assert _readable(event, [_sample(1.0, float("nan"))]) == event.message
    capped = SafetyEvent(1.0, Alarm.PRESSURE_CAPPED, Priority.LOW, "a command was clipped")
    assert _readable(capped, [_sample(1.0, 1.0)]) == "a command was clipped"

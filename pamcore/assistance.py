"""Assist-as-needed: how much the glove helps, per finger, repetition by repetition.

The law (``docs/active.md``) is the optimal assist-as-needed trainer of Emken, Benitez
and Reinkensmeyer (2007, "Human-robot cooperative movement training", J. NeuroEng.
Rehabil. 4:8): an error-based update with a forgetting factor, which bounds the errors
while reducing the assistance when they are small, after the error-and-effort model of
adaptation of Emken et al. (2007, J. Neurophysiol. 97). Wolbrecht et al. (2008,
"Optimizing compliant, model-based robotic assistance to promote neurorehabilitation",
IEEE TNSRE 16) run the same idea inside a movement, as a decay of the assistive model's
parameters. Per finger, after repetition ``i``:

    a[i+1] = clip(f · a[i] + g · max(0, e[i] − tol), floor, 1)

* ``a`` the assistance level, 0-1: during the movement the glove's flexing chamber may
  rise to at most ``a`` × the pressure that alone holds the finger at the target (with a
  stated headroom, :func:`full_assistance_kpa`); the tracking controller commands what the
  finger still needs, so the glove adds only what the patient lacks, up to that ceiling
  (1: the glove alone moves the finger to the target). A ceiling and not a scaling: a
  controller with integral action would win back any scaling of its own command within
  the movement (measured on the twin: at a scaling of 0.5 a patient with no movement still
  reached 83 % of it), and the law would learn nothing;
* ``e`` the repetition's shortfall: how far the finger stayed from the target at the
  movement's deadline, as a fraction of the movement (0 reached, 1 did not move);
* ``f`` the forgetting factor (< 1): with no error the assistance decays geometrically,
  so the patient is given room to do more (Emken's "slacking" term);
* ``g`` the error gain: a shortfall raises the assistance;
* ``tol`` the success band: a repetition within it is a success and adds no error (the
  role of Emken et al.'s error weighting function, which makes the trainer disregard a
  person's natural variability; theirs is smooth, ours a dead band).

Steady state, a patient lacking a share ``1 − τ`` of the movement (shortfall ≈ 1 − τ −
a for the assistance's share a): a* = g (1 − τ − tol) / (1 − f + g), reached when the
iteration's slope f − g is inside (−1, 1), so g < 1 + f (a larger gain overshoots from
one repetition to the next and never settles). With the defaults a patient with no
voluntary movement settles at 0.84 (a fully assisted repetition every time the level
dips: they fail, it rises) and one who moves fully alone decays at ``f`` per repetition
to the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pamcore.calibration import FingerLoadCalibration, calibrate_finger_load
from pamcore.exceptions import require_finite_in_range
from pamcore.model import FloatArray, PamModel, static_angle
from pamcore.parameters import N_FINGERS

HEADROOM = 1.25
"""Full assistance is this much more than the static holding pressure: the PAM's
hysteresis and the finger's damping take more than the static torque to get there (on the
twin 1.25 reaches the target in 3 s with no help from the patient)."""


@dataclass(frozen=True)
class AssistanceLaw:
    """The update's parameters (dimensionless); defaults and sources in ``docs/active.md``."""

    forgetting: float = 0.9
    """f, below 1 as the law needs (ours: the level halves in about 7 successes)."""
    error_gain: float = 1.5
    """g, per unit of shortfall, below 1 + f (ours: a patient with no movement settles at
    0.84, within 3 repetitions)."""
    tolerance: float = 0.1
    """The success band, as a fraction of the movement."""
    initial: float = 1.0
    """The first repetition's level: fully assisted, then learnt."""
    floor: float = 0.0
    """The least level: 0 lets a patient who can, move with the glove vented."""

    def __post_init__(self) -> None:
        require_finite_in_range("forgetting", self.forgetting, 0.0, 1.0, high_inclusive=False)
        require_finite_in_range(
            "error_gain", self.error_gain, 0.0, 1.0 + self.forgetting, high_inclusive=False
        )
        require_finite_in_range("tolerance", self.tolerance, 0.0, 0.5)
        require_finite_in_range("floor", self.floor, 0.0, 1.0)
        require_finite_in_range("initial", self.initial, self.floor, 1.0)

    def start(self) -> FloatArray:
        """The levels of the first repetition, ``(5,)``."""
        return np.full(N_FINGERS, self.initial)

    def next_level(self, level: FloatArray, shortfall: FloatArray) -> FloatArray:
        """The levels after a repetition with these shortfalls, ``(5,)`` each."""
        error = np.maximum(np.asarray(shortfall, dtype=np.float64) - self.tolerance, 0.0)
        return np.asarray(
            np.clip(self.forgetting * np.asarray(level) + self.error_gain * error, self.floor, 1.0)
        )

    def succeeded(self, shortfall: FloatArray) -> np.ndarray:
        """Which fingers reached the target within the success band."""
        return np.asarray(shortfall) <= self.tolerance


def shortfall(reached_rad: FloatArray, start_rad: FloatArray, target_rad: FloatArray) -> FloatArray:
    """How far each finger stayed from the target, as a fraction of its movement, 0-1.

    A finger asked to move less than 0.01 rad, or reading NaN, counts as reached (0): it
    was not part of the movement, or its sensor cannot say.
    """
    amplitude = np.asarray(target_rad, dtype=np.float64) - np.asarray(start_rad)
    left = np.asarray(target_rad) - np.asarray(reached_rad)
    moving = np.abs(amplitude) >= 0.01
    frac = np.divide(left, amplitude, out=np.zeros(N_FINGERS), where=moving)
    return np.asarray(np.clip(np.nan_to_num(frac, nan=0.0), 0.0, 1.0))


def full_assistance_kpa(
    model: PamModel, target_rad: FloatArray, headroom: float = HEADROOM
) -> FloatArray:
    """Chamber A's pressure at assistance 1, per finger, kPa: ``headroom`` × what holds the
    finger at ``target_rad`` against the PAM's own restoring torque (Eq. 21, static) and
    the finger's passive stiffness at Table 2's reach, as the controller's feed-forward
    reckons them (:func:`~pamcore.calibration.calibrate_finger_load`)."""
    target = np.asarray(target_rad, dtype=np.float64)
    load = calibrate_finger_load(model)
    torque = model.restoring_torque(target) + load.flexion_stiffness_n_m_rad * target
    return np.asarray(headroom * np.maximum(torque, 0.0) / model.torque_a_n_m_per_kpa)


@dataclass(frozen=True)
class YieldRule:
    """When a patient pushing against the glove makes it yield (``docs/active.md``)."""

    margin_rad: float = 0.6
    """How far the finger may stay behind where the measured pressures alone would hold
    it, in the direction they push (on the twin a finger moving with the glove lags by at
    most 0.65 rad, for at most 0.07 s beyond 0.6 rad; one pushing back, by 0.75-1.2 rad
    for as long as it pushes)."""
    hold_s: float = 0.3
    """... for this long: then that finger is vented until the next movement."""
    behind_setpoint_rad: float = 0.1
    """... and all that time the finger is this far behind its setpoint, in the direction
    the pressures push. A finger the glove's own controller keeps on its setpoint is moving
    with the glove: the pressures' lead over it is what the finger's dynamics need
    (damping, inertia, hysteresis, the chambers' lag), not a push. Without this the rule
    vented a paralysed patient's fingers on the twin itself in brisk movements (2 s: 3 or
    4 fingers in 3 repetitions, where the twin's followers lagged the pressures by up to
    0.8 rad, tracking their setpoint within 0.06), and on 8 of 8 hands of the robustness
    family. A patient pushing back keeps the finger 0.1-0.27 rad behind (the twin's, at
    0.04 N·m). Twice the band the release's setpoint keeps above a finger."""

    def __post_init__(self) -> None:
        require_finite_in_range("margin_rad", self.margin_rad, 0.1, 2.0)
        require_finite_in_range("hold_s", self.hold_s, 0.0, 5.0)
        require_finite_in_range("behind_setpoint_rad", self.behind_setpoint_rad, 0.0, 1.0)


def resistance_rad(
    model: PamModel, load: FingerLoadCalibration, angle_rad: FloatArray, pressure_kpa: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """How far each finger stays behind the angle its measured chamber pressures alone
    would hold it at (Eq. 21 static, with the finger's passive stiffness on the side the
    pressures push to), in the direction they push, rad, ``(5,)``; above zero something
    pushes back: the patient (co-contraction, a spasm) or the finger's own dynamics, which
    lag a changing pressure. And that direction, +1 flexion, −1 extension (0: no torque).
    ``pressure_kpa`` is ``(5, 2)``, chambers A and B."""
    p = np.asarray(pressure_kpa, dtype=np.float64)
    torque = model.pressure_torque(p[:, 0], p[:, 1])
    k = np.where(torque >= 0.0, load.flexion_stiffness_n_m_rad, load.extension_stiffness_n_m_rad)
    held = static_angle(model, p[:, 0], p[:, 1], k)
    push = np.sign(torque)
    return np.asarray((held - np.asarray(angle_rad)) * push), push

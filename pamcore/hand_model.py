"""The patient's hand, identified at the start of a session: each finger's stiffness and
hysteresis, as pamdash's controller's feed-forward uses them (``docs/control.md``).

The nominal feed-forward assumes the finger stiffness that stops each PAM at Table 2's
reach. A patient's finger is stiffer (spasticity, contracture, oedema) or softer than
that, and the feed-forward is then wrong by the difference, which the feedback and the
bounded adaptation must make good over the first cycles. A short, small identification
before tracking measures it instead:

1. **Protocol** (:func:`startup_schedule`, 13 s): chamber A, every finger at once, to the
   pressures the nominal model says bend it to 1/3, 2/3 and 1 of a target angle (half the
   smaller of the prescribed peak and the measured flexion), and back down through 2/3
   and 1/3, each held 2 s, then vented 2 s. Chamber B stays at its bias. The pressures
   are small and rise at 100 kPa/s; the supervisor caps and holds them as always.
2. **Fit** (:func:`fit_hand_model`): at the end of each hold the finger is still, so the
   static balance of the controller's own model holds::

       τ_A·u − G(θ) = k·θ + H·s

   with u the command sent to chamber A above its bias (kPa), G the PAM's restoring
   torque (Eq. 30), k the finger's flexion stiffness (N·m/rad), H the hysteresis torque
   (N·m) and s = +1 on the way up, −1 on the way down. Five holds, two unknowns: linear
   least squares. The valve's dead band makes the chamber settle below a rising command
   and above a falling one, so it reads as hysteresis, which is what a controller that
   commands (rather than measures) pressure must compensate.

A finger that moved less than :data:`MIN_MOVEMENT_RAD` across the holds (a contracture,
a glove that slipped), or whose estimate falls outside the stated bounds, is *not
determined*: it keeps its nominal values, and the result says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pamcore.calibration import calibrate_finger_load
from pamcore.controllers.setup import ControllerSetup
from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.identification import PROTOCOL_RISE_KPA_S, ExcitationSchedule, _rise_limited
from pamcore.model import FloatArray, PamModel
from pamcore.parameters import CHAMBER_A_MAX_KPA, FINGERS, N_FINGERS

HOLD_S = 2.0
"""Each pressure level is held this long, s: the paper twin's fingers settle within 1 s."""
SETTLED_S = 0.6
"""The last part of each hold that the fit averages, s."""
REST_S = 1.0
"""Vented before the first step, s."""
VENT_S = 2.0
"""Vented after the last step, before tracking starts, s: the finger returns to rest."""
UP_FRACTIONS = (1 / 3, 2 / 3, 1.0)
DOWN_FRACTIONS = (2 / 3, 1 / 3)
PROTOCOL_S = REST_S + HOLD_S * (len(UP_FRACTIONS) + len(DOWN_FRACTIONS)) + VENT_S
"""The protocol's length, s (13 s)."""
TARGET_FRACTION = 0.5
"""The protocol's largest step bends a finger (by the nominal model) to this fraction of
the smaller of the prescribed peak and the patient's measured flexion."""
MIN_MOVEMENT_RAD = 0.1
"""A finger whose angle spanned less than this across the holds is not determined, rad."""
STIFFNESS_BOUNDS = (0.2, 6.0)
"""The fitted flexion stiffness, as a multiple of the nominal (Table 2's reach): outside,
the finger is not determined."""
HYSTERESIS_MAX_N_M = 0.03
"""The fitted hysteresis torque is clipped to [0, this], N·m (pamdash's controller's own
bound on it, ``hysteresis_bound_n_m``)."""


@dataclass(frozen=True)
class HandModel:
    """Per finger, what the controller's feed-forward uses, ``(5,)`` each.

    Attributes:
        flexion_stiffness_n_m_rad: the finger's stiffness in flexion, N·m/rad (NaN where
            not determined).
        hysteresis_n_m: the hysteresis torque (elastomer and valve dead band), N·m (NaN
            where not determined).
        determined: whether the identification determined the finger; a finger that was
            not keeps the controller's nominal values (and ``note`` says why).
        residual_rad: the fit's RMS residual over the holds, as an angle, rad (NaN where
            not determined).
        moved_rad: how far the finger moved across the holds, rad.
        note: per finger, why it is not determined ("" where it is).
        source: ``"identified"`` (this session's start) or ``"session N"`` (reused).
    """

    flexion_stiffness_n_m_rad: FloatArray
    hysteresis_n_m: FloatArray
    determined: tuple[bool, ...]
    residual_rad: FloatArray
    moved_rad: FloatArray
    note: tuple[str, ...]
    source: str = "identified"

    def to_json(self) -> dict[str, Any]:
        """The stored form: one entry per finger, numbers rounded to what they mean."""

        def num(x: float, digits: int) -> float | None:
            return round(float(x), digits) if math.isfinite(x) else None

        return {
            "source": self.source,
            "fingers": {
                f: {
                    "flexion_stiffness_n_m_rad": num(self.flexion_stiffness_n_m_rad[i], 6),
                    "hysteresis_n_m": num(self.hysteresis_n_m[i], 6),
                    "determined": self.determined[i],
                    "residual_rad": num(self.residual_rad[i], 5),
                    "moved_rad": num(self.moved_rad[i], 4),
                    "note": self.note[i],
                }
                for i, f in enumerate(FINGERS)
            },
        }

    def summary(self) -> str:
        """One line for the session's events, per finger."""
        parts = []
        for i, f in enumerate(FINGERS):
            if self.determined[i]:
                parts.append(
                    f"{f} stiffness {self.flexion_stiffness_n_m_rad[i]:.4f} N·m/rad, "
                    f"hysteresis {self.hysteresis_n_m[i]:.4f} N·m"
                )
            else:
                parts.append(f"{f} not determined ({self.note[i]})")
        return "hand identified: " + "; ".join(parts)

    @classmethod
    def from_json(cls, data: dict[str, Any], source: str) -> HandModel:
        """Read a stored model back (``to_json``), to start another session from it."""
        try:
            rows = [data["fingers"][f] for f in FINGERS]
            determined = tuple(bool(r["determined"]) for r in rows)
            k, h, residual, moved = (
                np.array([math.nan if r[key] is None else float(r[key]) for r in rows])
                for key in (
                    "flexion_stiffness_n_m_rad",
                    "hysteresis_n_m",
                    "residual_rad",
                    "moved_rad",
                )
            )
            notes = tuple(str(r["note"]) for r in rows)
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError(
                "hand_model", f"the stored hand model is unreadable: {exc}"
            ) from None
        on = np.array(determined)
        if not (np.all(np.isfinite(k[on])) and np.all(k[on] > 0.0) and np.all(h[on] >= 0.0)):
            raise ParameterError("hand_model", "the stored hand model has non-physical values")
        return cls(k, h, determined, residual, moved, notes, source)


def nominal_stiffness(model: PamModel) -> FloatArray:
    """The finger stiffness the feed-forward assumes without identification: what stops
    each PAM at Table 2's reach with chamber A at its maximum, N·m/rad."""
    return calibrate_finger_load(model).flexion_stiffness_n_m_rad


def startup_schedule(
    model: PamModel,
    target_rad: FloatArray,
    dt_s: float,
    bias_kpa: float = 0.5,
    hysteresis_n_m: FloatArray | None = None,
) -> ExcitationSchedule:
    """The protocol (module docstring) for targets ``target_rad`` ``(5,)``, at ``dt_s``.

    Commands are absolute chamber pressures (bias included); chamber B stays at its bias;
    a finger whose target is 0 stays at the bias throughout.
    ``fit_until_s`` is the whole schedule (nothing is held back: there is nothing to
    predict, the session's tracking is the check).
    """
    require_finite_in_range("dt_s", dt_s, 0.001, 0.1)
    target = np.asarray(target_rad, dtype=np.float64)
    if target.shape != (N_FINGERS,) or not np.all(np.isfinite(target)) or np.any(target < 0.0):
        raise ParameterError("target_rad", "must be five finite angles >= 0 (0: left at rest)")
    hyst = np.zeros(N_FINGERS) if hysteresis_n_m is None else np.asarray(hysteresis_n_m)
    per = round(HOLD_S / dt_s)
    fractions = (*UP_FRACTIONS, *DOWN_FRACTIONS)
    levels = np.empty((len(fractions), N_FINGERS))
    k_nominal = nominal_stiffness(model)
    for j, f in enumerate(fractions):
        th = f * target
        torque = model.restoring_torque(th) + k_nominal * th + hyst
        level = np.clip(torque / model.torque_a_n_m_per_kpa, 0.0, CHAMBER_A_MAX_KPA - bias_kpa)
        levels[j] = np.where(target > 0.0, level, 0.0)
    a = (
        np.concatenate(
            [
                np.zeros((round(REST_S / dt_s), N_FINGERS)),
                np.repeat(levels, per, axis=0),
                np.zeros((round(VENT_S / dt_s), N_FINGERS)),
            ]
        )
        + bias_kpa
    )
    t = np.arange(a.shape[0], dtype=np.float64) * dt_s
    a = _rise_limited(a, t, PROTOCOL_RISE_KPA_S)
    return ExcitationSchedule(t, a, np.full_like(a, bias_kpa), float(t[-1] + dt_s))


def hold_means(schedule: ExcitationSchedule, values: FloatArray) -> FloatArray:
    """The mean of ``values`` ``(n, 5)`` (the schedule's periods) over the settled end of
    each hold: ``(holds, 5)``, NaN-tolerant (a dropped sample does not spoil a hold)."""
    dt = float(schedule.t_s[1] - schedule.t_s[0])
    per = round(HOLD_S / dt)
    tail = max(round(SETTLED_S / dt), 1)
    start = round(REST_S / dt)
    holds = len(UP_FRACTIONS) + len(DOWN_FRACTIONS)
    out = np.empty((holds, N_FINGERS))
    for j in range(holds):
        end = start + (j + 1) * per
        out[j] = np.nanmean(values[end - tail : end], axis=0)
    return out


def fit_hand_model(
    model: PamModel,
    schedule: ExcitationSchedule,
    measured_rad: FloatArray,
    sent_a_kpa: FloatArray,
    sent_b_kpa: FloatArray,
    bias_kpa: float = 0.5,
) -> HandModel:
    """Fit each finger's stiffness and hysteresis to the protocol's settled holds.

    ``measured_rad``, ``sent_a_kpa`` and ``sent_b_kpa`` are ``(n, 5)`` over the schedule's
    periods: the angles read and the pressures the supervisor sent (not what was asked:
    a held or capped command is what the finger felt).
    """
    n = schedule.t_s.shape[0]
    for name, arr in (
        ("measured_rad", measured_rad),
        ("sent_a_kpa", sent_a_kpa),
        ("sent_b_kpa", sent_b_kpa),
    ):
        if np.shape(arr) != (n, N_FINGERS):
            raise ParameterError(name, f"must be ({n}, {N_FINGERS}), got {np.shape(arr)}")
    theta = hold_means(schedule, measured_rad)
    u_a = hold_means(schedule, sent_a_kpa) - bias_kpa
    u_b = hold_means(schedule, sent_b_kpa) - bias_kpa
    signs = np.r_[np.ones(len(UP_FRACTIONS)), -np.ones(len(DOWN_FRACTIONS))]
    k_nominal = nominal_stiffness(model)
    k = np.full(N_FINGERS, np.nan)
    h = np.full(N_FINGERS, np.nan)
    residual = np.full(N_FINGERS, np.nan)
    determined: list[bool] = []
    notes: list[str] = []
    moved = np.nanmax(theta, axis=0) - np.nanmin(theta, axis=0)
    driven = np.ptp(schedule.command_a_kpa, axis=0) > 0.0
    for i in range(N_FINGERS):
        th = theta[:, i]
        if not driven[i]:
            determined.append(False)
            notes.append("not driven (not in this session)")
            continue
        if not np.all(np.isfinite(th)) or not np.all(np.isfinite(u_a[:, i])):
            determined.append(False)
            notes.append("no reading in some holds")
            continue
        if moved[i] < MIN_MOVEMENT_RAD:
            determined.append(False)
            notes.append(f"moved only {math.degrees(moved[i]):.1f}° across the holds")
            continue
        torque = (
            model.torque_a_n_m_per_kpa[i] * u_a[:, i]
            - model.torque_b_n_m_per_kpa[i] * u_b[:, i]
            - _restoring(model, i, th)
        )
        design = np.column_stack([th, signs])
        (k_i, h_i), *_ = np.linalg.lstsq(design, torque, rcond=None)
        low, high = (b * k_nominal[i] for b in STIFFNESS_BOUNDS)
        if not low <= k_i <= high:
            determined.append(False)
            notes.append(
                f"stiffness {k_i:.4f} N·m/rad outside {low:.4f}-{high:.4f} "
                f"({STIFFNESS_BOUNDS[0]}-{STIFFNESS_BOUNDS[1]}× nominal)"
            )
            continue
        h_i = min(max(float(h_i), 0.0), HYSTERESIS_MAX_N_M)
        fitted = design @ np.array([k_i, h_i])
        total_stiffness = _restoring_slope(model, i, float(np.mean(th))) + k_i
        residual[i] = float(np.sqrt(np.mean((torque - fitted) ** 2))) / total_stiffness
        k[i], h[i] = k_i, h_i
        determined.append(True)
        notes.append("")
    return HandModel(k, h, tuple(determined), residual, moved, tuple(notes))


def _restoring(model: PamModel, i: int, theta: FloatArray) -> FloatArray:
    """Finger ``i``'s G(θ) at the angles ``theta``, N·m."""
    return np.asarray(
        (model.linear_stiffness_n_m_rad[i] - model.cubic_stiffness_n_m_rad2[i] * theta) * theta
    )


def _restoring_slope(model: PamModel, i: int, theta: float) -> float:
    """dG/dθ of finger ``i`` at ``theta``, N·m/rad."""
    return float(
        model.linear_stiffness_n_m_rad[i] - 2.0 * model.cubic_stiffness_n_m_rad2[i] * theta
    )


HAND_MODEL_CONTROLLERS = frozenset({"pamdash"})
"""Controllers whose feed-forward uses the hand model (the others have none to adapt)."""


def with_hand_model(setup: ControllerSetup, hand: HandModel) -> ControllerSetup:
    """``setup`` with the identified finger stiffness and hysteresis; a finger that was
    not determined keeps ``setup``'s."""
    on = np.array(hand.determined)
    stiffness = (
        nominal_stiffness(setup.model)
        if setup.finger_stiffness_n_m_rad is None
        else setup.finger_stiffness_n_m_rad
    )
    return replace(
        setup,
        finger_stiffness_n_m_rad=np.where(on, hand.flexion_stiffness_n_m_rad, stiffness),
        hysteresis_n_m=np.where(on, hand.hysteresis_n_m, setup.hysteresis_n_m),
    )

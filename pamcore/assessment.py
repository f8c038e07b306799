"""Glove assessments, the numerics: the resistance test's trajectory and its analysis.

The assessment (``hardware.assessment``, ``docs/assessments.md``) moves each finger from
flexion into extension at a slow and a fast stated speed, closed loop, and records the
chamber pressures it took. The glove's own torque at each moment is what its model says
the PAM needs to be where it is, as fast as it moves (Eq. 21 without the finger):

    τ_glove = M(θ)·θ̈ + ζ·ω + (K_lin − K_cub·θ)·θ

and the pressure torque the chambers put on it is τ_p = k_A·p_A − k_B·p_B (measured
pressures). What is left, ``τ_extra = τ_p − τ_glove``, is the finger's: during an
extension it is modelled as

    τ_extra = b + K·θ + c·ω

fitted by least squares over the samples of both speeds: K (N·m/rad) is the **static
part**, the finger's stiffness; c (N·m·s/rad) is the **velocity-dependent part**, the
resistance that grows with the speed of the stretch (a spasticity indicator: it holds the
finger's viscous damping and, above the stretch-reflex threshold, its spastic resistance);
b takes the hysteresis and anything constant. The **resistance index** reports, besides,
the extra chamber pressure (kPa of chamber A, positive resisting the extension) at each
speed. It is *not* a Modified Ashworth score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pamcore.exceptions import ParameterError
from pamcore.model import FloatArray, PamModel

SLOW_SPEED_RAD_S = 0.2
"""The slow stretch, rad/s: below the spastic threshold the twin and Lance's definition
assume (a stretch reflex is velocity dependent; 0.2 rad/s ≈ 11°/s is the "as slow as
possible" speed of the Tardieu scale's V1)."""
FAST_SPEED_RAD_S = 1.0
"""The fast stretch, rad/s (57°/s): as fast as the glove extends a finger reliably (venting
chamber A and filling B), well above the twin's spastic threshold (0.5 rad/s)."""
TOP_FRACTION = 0.7
"""The stretch starts at this fraction of the finger's confirmed flexion range ..."""
BOTTOM_FRACTION = 0.15
"""... and ends at this fraction of it (never at the range's edges)."""
ANALYSIS_MARGIN = 0.2
"""The first and last fifth of each stretch are left out of the fit: the glove is
speeding up or slowing down there."""


@dataclass(frozen=True)
class StretchPlan:
    """The resistance test's desired angle for every finger, ``(n, 5)``, with its velocity
    and acceleration, sampled every ``dt_s``; ``slow`` and ``fast`` mark, per sample, the
    middle of each stretch (the samples the fit reads)."""

    dt_s: float
    angle_rad: FloatArray
    velocity_rad_s: FloatArray
    acceleration_rad_s2: FloatArray
    slow: np.ndarray
    fast: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.angle_rad.shape[0] * self.dt_s)


def _smoothstep_leg(a: FloatArray, b: FloatArray, seconds: float, dt: float) -> FloatArray:
    """From ``a`` to ``b`` ``(5,)`` in ``seconds``, minimum-jerk (zero speed at both ends)."""
    s = np.arange(round(seconds / dt)) * dt / seconds
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    return np.asarray(a + (b - a) * shape[:, None], dtype=np.float64)


def _constant_leg(a: FloatArray, b: FloatArray, speed: float, dt: float) -> FloatArray:
    """From ``a`` to ``b`` at ``speed`` rad/s, started and stopped over 0.3 s each."""
    blend = 0.3
    span = np.abs(b - a).max()
    seconds = span / speed + blend  # a leg of constant speed with smooth ends
    n = round(seconds / dt)
    t = np.arange(n) * dt
    # speed profile: ramps up over blend, holds, ramps down over blend (cosine)
    ramp = np.clip(np.minimum(t, seconds - t) / blend, 0.0, 1.0)
    v = 0.5 - 0.5 * np.cos(np.pi * ramp)
    frac = np.cumsum(v) * dt
    frac /= frac[-1]
    return np.asarray(a + (b - a) * frac[:, None], dtype=np.float64)


def stretch_plan(
    flexion_rad: FloatArray,
    dt_s: float = 0.01,
    slow_rad_s: float = SLOW_SPEED_RAD_S,
    fast_rad_s: float = FAST_SPEED_RAD_S,
) -> StretchPlan:
    """The resistance test for fingers with confirmed flexion ``flexion_rad`` ``(5,)``
    (0: that finger is not tested, held straight): flex to 70 % of the range over 2 s, hold
    2 s, extend to 15 % at ``slow_rad_s``, hold 1 s, flex back over 2 s, hold 2 s, extend at
    ``fast_rad_s``, hold 1 s. Each stretch spans the same angle on every tested finger's
    range, so the fingers finish together."""
    if not 0.0 < slow_rad_s < fast_rad_s <= 3.0:
        raise ParameterError(
            "speeds", f"need 0 < slow < fast <= 3 rad/s, got {slow_rad_s:g}, {fast_rad_s:g}"
        )
    flex = np.asarray(flexion_rad, dtype=np.float64)
    top, bottom, rest = TOP_FRACTION * flex, BOTTOM_FRACTION * flex, np.zeros_like(flex)

    def hold(x: FloatArray, seconds: float) -> FloatArray:
        return np.repeat(x[None, :], round(seconds / dt_s), axis=0)

    slow = _constant_leg(top, bottom, slow_rad_s, dt_s)
    fast = _constant_leg(top, bottom, fast_rad_s, dt_s)
    legs = [
        _smoothstep_leg(rest, top, 2.0, dt_s),
        hold(top, 2.0),
        slow,
        hold(bottom, 1.0),
        _smoothstep_leg(bottom, top, 2.0, dt_s),
        hold(top, 2.0),
        fast,
        hold(bottom, 1.0),
    ]
    angle = np.concatenate(legs)
    starts = np.cumsum([0] + [x.shape[0] for x in legs])
    marks = []
    for position in (2, 6):  # the slow and the fast stretch
        start, n = int(starts[position]), legs[position].shape[0]
        m = np.zeros(angle.shape[0], dtype=bool)
        m[start + round(ANALYSIS_MARGIN * n) : start + round((1 - ANALYSIS_MARGIN) * n)] = True
        marks.append(m)
    velocity = np.gradient(angle, dt_s, axis=0)
    return StretchPlan(dt_s, angle, velocity, np.gradient(velocity, dt_s, axis=0), *marks)


@dataclass(frozen=True)
class ResistanceIndex:
    """One finger's resistance to being extended by the glove (see the module docstring).

    Attributes:
        stiffness_n_m_rad: K, the static part, N·m/rad.
        velocity_n_m_s_rad: c, the velocity-dependent part, N·m·s/rad.
        slow_kpa, fast_kpa: the extra chamber pressure the finger took at each speed, mean
            over the stretch, kPa of chamber A (positive: resisting the extension).
        slow_rad_s, fast_rad_s: the speeds the finger really moved at (mean), rad/s.
    """

    stiffness_n_m_rad: float
    velocity_n_m_s_rad: float
    slow_kpa: float
    fast_kpa: float
    slow_rad_s: float
    fast_rad_s: float


def steady_peak(trace: FloatArray, dt_s: float, window_s: float = 0.2) -> FloatArray:
    """The largest value ``(f,)`` of a noisy ``(n, f)`` trace held for ``window_s``: the peak
    of its moving average (the raw maximum of n noisy readings is biased up by the noise,
    about 2.5 standard deviations for a few hundred)."""
    w = min(max(round(window_s / dt_s), 1), trace.shape[0])
    c = np.cumsum(np.vstack([np.zeros((1, trace.shape[1])), trace]), axis=0)
    return np.asarray(((c[w:] - c[:-w]) / w).max(axis=0), dtype=np.float64)


def smoothed_derivative(x: FloatArray, dt_s: float, window_s: float = 0.1) -> FloatArray:
    """d x/dt ``(n, f)`` of a noisy ``(n, f)`` signal: a moving average over ``window_s``,
    then central differences (the flex sensor's noise would swamp a raw difference)."""
    w = max(round(window_s / dt_s), 1)
    kernel = np.ones(w) / w
    pad = np.pad(x, ((w, w), (0, 0)), mode="edge")
    smooth = np.stack(
        [np.convolve(pad[:, i], kernel, mode="same") for i in range(x.shape[1])], axis=1
    )[w:-w]
    return np.asarray(np.gradient(smooth, dt_s, axis=0), dtype=np.float64)


def resistance_index(
    model: PamModel,
    dt_s: float,
    angle_rad: FloatArray,
    pressure_a_kpa: FloatArray,
    pressure_b_kpa: FloatArray,
    slow: np.ndarray,
    fast: np.ndarray,
) -> list[ResistanceIndex | None]:
    """Each finger's resistance index from a recorded resistance test ``(n, 5)`` each
    (measured angle and chamber pressures at ``dt_s``; ``slow``, ``fast`` ``(n,)`` mark the
    stretches' samples), with ``model`` the glove's own (the identified twin's PAMs); a
    finger that did not move at two distinct speeds gets ``None``."""
    omega = smoothed_derivative(angle_rad, dt_s)
    alpha = smoothed_derivative(omega, dt_s)
    torque_p = model.pressure_torque(pressure_a_kpa, pressure_b_kpa)
    glove = (
        model.inertia(angle_rad) * alpha
        + model.damping_n_m_s_rad * omega
        + model.restoring_torque(angle_rad)
    )
    extra = torque_p - glove
    out: list[ResistanceIndex | None] = []
    used = slow | fast
    for i in range(angle_rad.shape[1]):
        ok = used & np.isfinite(extra[:, i]) & np.isfinite(omega[:, i])
        v_slow = -float(np.mean(omega[slow & ok, i])) if np.any(slow & ok) else 0.0
        v_fast = -float(np.mean(omega[fast & ok, i])) if np.any(fast & ok) else 0.0
        if not (v_slow > 0.02 and v_fast > 1.5 * v_slow):
            out.append(None)
            continue
        design = np.column_stack([np.ones(ok.sum()), angle_rad[ok, i], omega[ok, i]])
        (_, k, c), *_ = np.linalg.lstsq(design, extra[ok, i], rcond=None)
        per_kpa = float(model.torque_a_n_m_per_kpa[i])
        out.append(
            ResistanceIndex(
                stiffness_n_m_rad=float(k),
                velocity_n_m_s_rad=float(c),
                slow_kpa=-float(np.mean(extra[slow & ok, i])) / per_kpa,
                fast_kpa=-float(np.mean(extra[fast & ok, i])) / per_kpa,
                slow_rad_s=v_slow,
                fast_rad_s=v_fast,
            )
        )
    return out

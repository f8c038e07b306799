"""pamdash's controller: model feed-forward, PI feedback on an observed state, bounded adaptation.

The design and its stability argument are in ``docs/control.md``. Per finger, each period:

1. **Velocity observer.** An α-β filter (the steady-state Kalman filter of a
   constant-velocity model) on the measured angle gives θ̂ and ω̂; the gains follow from
   the sensor noise and an assumed acceleration noise (:func:`alpha_beta_gains`).
2. **Feed-forward from the identified static model.** The torque that holds the
   desired angle against the PAM's own stiffness (Eq. 21 without its derivative terms)
   and the finger's (at Table 2's reach), plus the damping and
   hysteresis torques of the desired motion, through the inverse of the valve and
   tube's first-order lag, divided by chamber A's moment per kPa.
3. **PI feedback with derivative on the observer**, in kPa: kp·e + ki·∫e + kd·(θ̇d − ω̂).
4. **Bounded adaptation** of three feed-forward parameters with physical units: a
   stiffness correction ΔK (N·m/rad), the hysteresis torque H (N·m) and the damping c
   (N·m·s/rad), by a gradient law on the filtered error, each projected onto a stated
   interval, with leakage towards its identified value, and frozen while the command is
   at a chamber limit (so a limit never winds the estimates up).
5. **Limits.** The command is clipped to chamber A's maximum and chamber B's (as
   A-equivalent kPa); the integral is held while clipped in the error's direction
   (conditional integration) and bounded; the command's rate is limited below the
   safety supervisor's rise limit.

The kernel's ``omega`` input is not used: the observer is the controller's own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from pamcore.calibration import calibrate_finger_load
from pamcore.controllers.base import Controller, pack_split
from pamcore.controllers.setup import ControllerSetup
from pamcore.exceptions import require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

# Parameter columns, shape (5, N_PARAMS).
KP = 0
KI = 1
KD = 2
I_LIMIT = 3
NOISE_RATIO = 4  # σ_a/σ_v, 1/s²
LAG = 5
TORQUE_A = 6
K_LIN = 7
K_CUB = 8
K_FLEX = 9
K_EXT = 10
DAMPING0 = 11
HYST0 = 12
HYST_VELOCITY = 13
GAMMA_K = 14
GAMMA_H = 15
GAMMA_C = 16
LEAKAGE = 17
DK_MAX = 18
H_MAX = 19
C_MAX = 20
ERROR_TIME = 21
MAX_A = 22
MIN_U = 23
RATE = 24
REF_FILTER = 25
N_PARAMS = 26

# State columns, shape (5, N_STATE).
THETA_HAT = 0
OMEGA_HAT = 1
INTEGRAL = 2  # ki·∫e dt, kPa
DK = 3
HYST = 4
DAMP = 5
LAST_U = 6
STARTED = 7
REF_VELOCITY = 8
N_STATE = 9


@dataclass(frozen=True)
class PamdashSettings:
    """Every setting of pamdash's controller, with its unit (``docs/control.md``).

    Attributes:
        kp: proportional gain, kPa/rad.
        ki: integral gain, kPa/(rad·s).
        kd: derivative gain on θ̇d − ω̂, kPa·s/rad.
        i_limit_kpa: bound on the integral's contribution, kPa.
        pressure_lag_s: the valve and tube's lag the feed-forward inverts (first order), s.
        damping_prior_n_m_s_rad: the finger and glove's damping before adaptation,
            N·m·s/rad (the paper twin's, 0.02-0.055; identification replaces it).
        acceleration_noise_rad_s2: the observer's assumed acceleration noise, rad/s².
        sensor_noise_rad: the flex sensor's noise the observer weighs against, rad.
        hysteresis_velocity_rad_s: the velocity over which the hysteresis feed-forward
            turns from one direction to the other (tanh), rad/s.
        gamma_stiffness, gamma_hysteresis, gamma_damping: adaptation gains, in the
            parameter's unit per (rad·s) of filtered error times regressor.
        leakage_per_s: pull of each estimate towards its identified value, 1/s.
        stiffness_bound_n_m_rad: |ΔK| ≤ this, N·m/rad.
        hysteresis_bound_n_m: 0 ≤ H ≤ this, N·m.
        damping_bound_n_m_s_rad: 0 ≤ c ≤ this, N·m·s/rad.
        error_time_s: the filtered error is e + error_time·(θ̇d − ω̂), s.
        rate_kpa_s: the command's largest change per second, kPa/s (below the
            safety supervisor's rise limit, 600 kPa/s).
        reference_filter_s: time constant of the low-pass on the desired velocity, s.
    """

    kp: float = 250.0
    ki: float = 250.0
    kd: float = 15.0
    i_limit_kpa: float = 60.0
    pressure_lag_s: float = 0.12
    damping_prior_n_m_s_rad: float = 0.04
    acceleration_noise_rad_s2: float = 5.0
    sensor_noise_rad: float = 0.005
    hysteresis_velocity_rad_s: float = 0.02
    gamma_stiffness: float = 0.002
    gamma_hysteresis: float = 0.002
    gamma_damping: float = 0.1
    leakage_per_s: float = 0.001
    stiffness_bound_n_m_rad: float = 0.05
    hysteresis_bound_n_m: float = 0.03
    damping_bound_n_m_s_rad: float = 0.2
    error_time_s: float = 0.2
    rate_kpa_s: float = 500.0
    reference_filter_s: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            low, high = SETTING_RANGES[f.name]
            require_finite_in_range(f.name, getattr(self, f.name), low, high)


SETTING_RANGES: dict[str, tuple[float, float]] = {
    "kp": (0.0, 5000.0),
    "ki": (0.0, 5000.0),
    "kd": (0.0, 500.0),
    "i_limit_kpa": (0.0, 180.0),
    "pressure_lag_s": (0.0, 1.0),
    "damping_prior_n_m_s_rad": (0.0, 10.0),
    "acceleration_noise_rad_s2": (1e-3, 1e4),
    "sensor_noise_rad": (1e-5, 0.5),
    "hysteresis_velocity_rad_s": (1e-4, 10.0),
    "gamma_stiffness": (0.0, 10.0),
    "gamma_hysteresis": (0.0, 10.0),
    "gamma_damping": (0.0, 10.0),
    "leakage_per_s": (0.0, 10.0),
    "stiffness_bound_n_m_rad": (0.0, 1.0),
    "hysteresis_bound_n_m": (0.0, 1.0),
    "damping_bound_n_m_s_rad": (0.0, 10.0),
    "error_time_s": (0.0, 10.0),
    "rate_kpa_s": (1.0, 1e5),
    "reference_filter_s": (0.0, 1.0),
}
"""Allowed range of each setting, inclusive (``docs/control.md``); ``--set`` goes through
:mod:`pamcore.controllers.settings`."""


@njit(cache=True)
def alpha_beta_gains(tracking_index: float) -> tuple[float, float]:
    """Steady-state Kalman gains (α, β) of a constant-velocity model, from Kalata's
    tracking index λ = σ_a·dt²/σ_v: r = (4 + λ − √(8λ + λ²))/4; α = 1 − r²;
    β = 2(2 − α) − 4√(1 − α)."""
    lam = tracking_index
    r = (4.0 + lam - math.sqrt(8.0 * lam + lam * lam)) / 4.0
    alpha = 1.0 - r * r
    beta = 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(1.0 - alpha)
    return alpha, beta


@njit(cache=True)
def pamdash_kernel(
    params: FloatArray,
    state: FloatArray,
    valid: np.ndarray,
    theta: FloatArray,
    omega: FloatArray,
    yd: FloatArray,
    yd_dot: FloatArray,
    yd_ddot: FloatArray,
    dt: float,
    out: FloatArray,
) -> None:
    for i in range(theta.shape[0]):
        if not valid[i]:
            continue
        p = params[i]
        s = state[i]
        # 1. Observer (α-β): predict, then correct with the innovation.
        if s[STARTED] == 0.0:
            s[THETA_HAT] = theta[i]
            s[OMEGA_HAT] = 0.0
            s[REF_VELOCITY] = yd_dot[i]
            s[STARTED] = 1.0
        # The reference's velocity, low-passed: a live source's setpoint arrives in
        # steps whose difference quotient the feed-forward would amplify.
        # The filter's lag is made good with the desired acceleration where the trajectory
        # gives one (a live source gives none, and its steps are what is filtered).
        s[REF_VELOCITY] += dt / (p[REF_FILTER] + dt) * (yd_dot[i] - s[REF_VELOCITY])
        ref_velocity = s[REF_VELOCITY] + p[REF_FILTER] * yd_ddot[i]
        alpha, beta = alpha_beta_gains(p[NOISE_RATIO] * dt * dt)
        predicted = s[THETA_HAT] + dt * s[OMEGA_HAT]
        innovation = theta[i] - predicted
        s[THETA_HAT] = predicted + alpha * innovation
        s[OMEGA_HAT] += beta * innovation / dt
        e = yd[i] - s[THETA_HAT]
        de = ref_velocity - s[OMEGA_HAT]
        # 2. Feed-forward: the torque of the desired motion (static model, adapted
        # terms), through the inverse of the pressure path's first-order lag.
        ref = yd[i]
        k_finger = p[K_FLEX] if ref > 0.0 else p[K_EXT]
        direction = math.tanh(ref_velocity / p[HYST_VELOCITY])
        stiffness = p[K_LIN] - p[K_CUB] * ref + k_finger + s[DK]
        torque = stiffness * ref + s[DAMP] * ref_velocity + s[HYST] * direction
        torque_rate = (stiffness - p[K_CUB] * ref) * ref_velocity + s[DAMP] * yd_ddot[i]
        u_ff = (torque + p[LAG] * torque_rate) / p[TORQUE_A]
        # 3. PI with derivative on the observer.
        u = u_ff + p[KP] * e + s[INTEGRAL] + p[KD] * de
        # 5. Limits: chamber ranges and rate.
        clipped = min(max(u, p[MIN_U]), p[MAX_A])
        step = p[RATE] * dt
        clipped = min(max(clipped, s[LAST_U] - step), s[LAST_U] + step)
        saturated = clipped != u
        # Conditional integration: hold the integral while the command is clipped in
        # the direction the error would push it.
        if not (saturated and (u - clipped) * e > 0.0):
            s[INTEGRAL] = min(max(s[INTEGRAL] + dt * p[KI] * e, -p[I_LIMIT]), p[I_LIMIT])
        # 4. Bounded adaptation, frozen at a limit.
        if not saturated:
            err = e + p[ERROR_TIME] * de
            s[DK] += dt * (p[GAMMA_K] * err * ref - p[LEAKAGE] * s[DK])
            s[HYST] += dt * (p[GAMMA_H] * err * direction - p[LEAKAGE] * (s[HYST] - p[HYST0]))
            s[DAMP] += dt * (p[GAMMA_C] * err * ref_velocity - p[LEAKAGE] * (s[DAMP] - p[DAMPING0]))
            s[DK] = min(max(s[DK], -p[DK_MAX]), p[DK_MAX])
            s[HYST] = min(max(s[HYST], 0.0), p[H_MAX])
            s[DAMP] = min(max(s[DAMP], 0.0), p[C_MAX])
        s[LAST_U] = clipped
        out[i, 0] = clipped
        out[i, 1] = 0.0


def pack_pamdash(setup: ControllerSetup, settings: PamdashSettings) -> FloatArray:
    """The kernel's ``(5, N_PARAMS)`` parameter array."""
    s = settings
    m = setup.model
    # The finger's stiffness as identified at the session's start (pamcore.hand_model),
    # else at Table 2's reach; never from the patient's measured range: a range limited
    # by anything but the glove's pressure (a contracture, a clinician's caution) would
    # read as a stiff finger and make the feed-forward overshoot.
    load = calibrate_finger_load(m)
    flexion_stiffness = (
        load.flexion_stiffness_n_m_rad
        if setup.finger_stiffness_n_m_rad is None
        else np.asarray(setup.finger_stiffness_n_m_rad, dtype=np.float64)
    )
    split = pack_split(m, setup.limits)
    p = np.zeros((N_FINGERS, N_PARAMS))
    p[:, KP] = s.kp
    p[:, KI] = s.ki
    p[:, KD] = s.kd
    p[:, I_LIMIT] = s.i_limit_kpa
    p[:, NOISE_RATIO] = s.acceleration_noise_rad_s2 / s.sensor_noise_rad
    p[:, LAG] = s.pressure_lag_s
    p[:, TORQUE_A] = m.torque_a_n_m_per_kpa
    p[:, K_LIN] = m.linear_stiffness_n_m_rad
    p[:, K_CUB] = m.cubic_stiffness_n_m_rad2
    p[:, K_FLEX] = flexion_stiffness
    p[:, K_EXT] = load.extension_stiffness_n_m_rad
    p[:, DAMPING0] = m.damping_n_m_s_rad + s.damping_prior_n_m_s_rad
    p[:, HYST0] = np.asarray(setup.hysteresis_n_m, dtype=np.float64)
    p[:, HYST_VELOCITY] = s.hysteresis_velocity_rad_s
    p[:, GAMMA_K] = s.gamma_stiffness
    p[:, GAMMA_H] = s.gamma_hysteresis
    p[:, GAMMA_C] = s.gamma_damping
    p[:, LEAKAGE] = s.leakage_per_s
    p[:, DK_MAX] = s.stiffness_bound_n_m_rad
    p[:, H_MAX] = s.hysteresis_bound_n_m
    p[:, C_MAX] = s.damping_bound_n_m_s_rad
    p[:, ERROR_TIME] = s.error_time_s
    p[:, MAX_A] = setup.limits.max_a_kpa
    p[:, MIN_U] = -setup.limits.max_b_kpa / split[:, 3]
    p[:, RATE] = s.rate_kpa_s
    p[:, REF_FILTER] = s.reference_filter_s
    return p


def make_pamdash(setup: ControllerSetup, settings: PamdashSettings | None = None) -> Controller:
    """pamdash's controller (``docs/control.md``)."""
    s = settings or PamdashSettings()
    params = pack_pamdash(setup, s)
    state = np.zeros((N_FINGERS, N_STATE))
    state[:, HYST] = params[:, HYST0]
    state[:, DAMP] = params[:, DAMPING0]
    return Controller(
        "pamdash", pamdash_kernel, params, state, pack_split(setup.model, setup.limits)
    )

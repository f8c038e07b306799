"""RBF neural-network adaptive control, Section 3.2 (RBFNNO and the unoptimised RBFNN).

Control law, Eq. (36), with the desired *acceleration* (the paper prints ẏd;
Eq. (34)'s error dynamics need ÿd)::

    u = [-f̂(x) + ÿd + kp·e + kd·ė] / g(x),   f̂(x) = Ŵᵀ h(x)

with h the Gaussian kernels of Eq. (22), g(x) = kp_A / M(θ) from the nominal
Eq. (21), and the adaptive law Eq. (37), Ŵ' = -γ·Eᵀ P B·h(x), integrated by
forward Euler at the control period. P solves Eq. (A8).

The network's input x is the *desired* state (θd, θ̇d), the same signals the
centres are clustered on (Section 3.2.1); the paper does not say which state
it feeds the network. We tried the measured state (θ, θ̇) first, and on the
twin the command chattered between 0 and 180 kPa on every finger: at the
paper's gains the learning loop through state-dependent kernels is unstable
at a 100 Hz control rate (on a noise-free twin it held only at 10 kHz), and
on the passive protocol the kernels are narrow in θ̇ (the desired velocity
stays within ±0.18 rad/s) while the measured velocity carries about
0.3 rad/s of sensor noise. With x = (θd, θ̇d) the kernels are functions of
time alone (a desired-compensation adaptive law).

The same kernel serves the feed-forward variant (``pamcore.controllers.feedforward``)
with its extra columns set; for the paper's controllers they are zero and the
law is exactly the one above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import linalg

from pamcore.controllers.base import Controller, pack_split
from pamcore.controllers.setup import ControllerSetup
from pamcore.exceptions import require_finite_in_range
from pamcore.kmeans import RbfLayout, grid_layout, improved_kmeans_layout
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

# Parameter columns.
KP = 0
KD = 1
GAMMA = 2
P12 = 3
P22 = 4
TORQUE_A = 5
MASS_L2 = 6
EXTRA_INERTIA = 7
LEAKAGE = 8
FF_K_LIN = 9
FF_K_CUB = 10
FF_K_FLEX = 11
FF_K_EXT = 12
FF_DAMPING = 13
FF_LEAD = 14
FF_HYSTERESIS = 15
FF_ON = 16
GAIN_SCALE = 17
NODES = 18
HEADER = 19  # centres θ, centres θ̇ and widths follow, ``nodes`` each


MODEL_ANGLE_LIMIT_RAD = math.pi
"""Angles beyond which the controller's M(θ) is held constant."""


@dataclass(frozen=True)
class RbfGains:
    """The paper's settings (Section 4.3): Q = 500 I, kp = 30, kd = 50, γ = 1200."""

    kp: float = 30.0
    kd: float = 50.0
    gamma: float = 1200.0
    q: float = 500.0
    gain_scale: float = 1.0

    def __post_init__(self) -> None:
        require_finite_in_range("kp", self.kp, 0.0, 1e6, low_inclusive=False)
        require_finite_in_range("kd", self.kd, 0.0, 1e6, low_inclusive=False)
        require_finite_in_range("gamma", self.gamma, 0.0, 1e9)
        require_finite_in_range("q", self.q, 0.0, 1e9, low_inclusive=False)


def lyapunov_p(kp: float, kd: float, q: float) -> FloatArray:
    """P of Eq. (A8): Λᵀ P + P Λ = -Q with Λ = [[0, 1], [-kp, -kd]], Q = q·I."""
    lam = np.array([[0.0, 1.0], [-kp, -kd]])
    p = linalg.solve_continuous_lyapunov(lam.T, -q * np.eye(2))
    return np.asarray(0.5 * (p + p.T))


@njit(cache=True)
def rbf_adaptive_kernel(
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
        w = state[i]
        n = int(p[NODES])
        th = theta[i]
        om = omega[i]
        e = yd[i] - th
        de = yd_dot[i] - om
        f_hat = 0.0
        s = p[P12] * e + p[P22] * de  # Eᵀ P B
        for j in range(n):
            dth = yd[i] - p[HEADER + j]
            dom = yd_dot[i] - p[HEADER + n + j]
            b = p[HEADER + 2 * n + j]
            h = math.exp(-(dth * dth + dom * dom) / (2.0 * b * b))  # Eq. (22)
            f_hat += w[j] * h
            w[j] += dt * (-p[GAMMA] * s * h - p[LEAKAGE] * w[j])  # Eq. (37)
        # Eq. (21)'s series for M(θ) holds for bending, not beyond: clamp so a wild
        # reading can never make the inertia vanish.
        th_m = min(max(th, -MODEL_ANGLE_LIMIT_RAD), MODEL_ANGLE_LIMIT_RAD)
        inertia = (1.0 / 20.0 - th_m * th_m / 504.0) * p[MASS_L2] + p[EXTRA_INERTIA]
        g = p[GAIN_SCALE] * p[TORQUE_A] / inertia
        u = (-f_hat + yd_ddot[i] + p[KP] * e + p[KD] * de) / g  # Eq. (36)
        if p[FF_ON] > 0.0:
            ref = yd[i] + p[FF_LEAD] * yd_dot[i]
            k_finger = p[FF_K_FLEX] if ref > 0.0 else p[FF_K_EXT]
            torque = (p[FF_K_LIN] - p[FF_K_CUB] * ref + k_finger) * ref
            torque += p[FF_DAMPING] * yd_dot[i]
            torque += p[FF_HYSTERESIS] * math.tanh(yd_dot[i] / 0.02)
            u += torque / p[TORQUE_A]
        out[i, 0] = u
        out[i, 1] = 0.0


def pack_rbf(
    setup: ControllerSetup,
    layouts: list[RbfLayout],
    gains: RbfGains,
    extra: dict[int, FloatArray] | None = None,
) -> FloatArray:
    """Pack the kernel's ``(5, HEADER + 3·nodes)`` parameter array."""
    n = layouts[0].centres.shape[0]
    p = np.zeros((N_FINGERS, HEADER + 3 * n))
    pm = lyapunov_p(gains.kp, gains.kd, gains.q)
    p[:, KP] = gains.kp
    p[:, KD] = gains.kd
    p[:, GAMMA] = gains.gamma
    p[:, P12] = pm[0, 1]
    p[:, P22] = pm[1, 1]
    p[:, TORQUE_A] = setup.model.torque_a_n_m_per_kpa
    p[:, MASS_L2] = setup.model.mass_length2_kg_m2
    p[:, NODES] = n
    p[:, GAIN_SCALE] = gains.gain_scale
    for i, lay in enumerate(layouts):
        p[i, HEADER : HEADER + n] = lay.centres[:, 0]
        p[i, HEADER + n : HEADER + 2 * n] = lay.centres[:, 1]
        p[i, HEADER + 2 * n :] = lay.widths
    for col, values in (extra or {}).items():
        p[:, col] = values
    return p


def kmeans_layouts(setup: ControllerSetup) -> list[RbfLayout]:
    """One improved-k-means layout per finger, from that finger's desired samples."""
    rng = np.random.default_rng(setup.seed)
    layouts = []
    for i in range(N_FINGERS):
        samples = setup.desired_samples[:, i, :]
        if np.ptp(samples[:, 0]) == 0.0 and np.ptp(samples[:, 1]) == 0.0:
            # A finger held at rest: no motion to cluster, spread the centres
            # over a small neighbourhood so the kernels stay well defined.
            samples = samples[0] + rng.normal(0.0, 0.05, (max(setup.nodes * 4, 40), 2))
        layouts.append(improved_kmeans_layout(samples, setup.nodes, rng))
    return layouts


def rbf_controller(name: str, setup: ControllerSetup, params: FloatArray) -> Controller:
    """A controller on :func:`rbf_adaptive_kernel`, weights starting at zero (Section 4.3)."""
    return Controller(
        name,
        rbf_adaptive_kernel,
        params,
        np.zeros((N_FINGERS, setup.nodes)),
        pack_split(setup.model, setup.limits),
    )


def make_rbfnno(setup: ControllerSetup, gains: RbfGains | None = None) -> Controller:
    """The paper's RBFNNO: improved k-means centres, variance-based widths."""
    g = gains or RbfGains()
    return rbf_controller("rbfnno", setup, pack_rbf(setup, kmeans_layouts(setup), g))


def make_rbfnn(setup: ControllerSetup, gains: RbfGains | None = None) -> Controller:
    """The unoptimised RBFNN: grid centres, one width, same law."""
    g = gains or RbfGains()
    layouts = [grid_layout(setup.desired_samples[:, i, :], setup.nodes) for i in range(N_FINGERS)]
    return rbf_controller("rbfnn", setup, pack_rbf(setup, layouts, g))

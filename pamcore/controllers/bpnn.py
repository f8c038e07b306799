"""BP neural-network PID (BP-PID), one of the paper's comparison controllers (Figure 17).

The classic scheme (e.g. Liu Jinkun, "Advanced PID control and its MATLAB
simulation"): per finger a 4-5-3 back-propagation network tunes the gains of
an incremental PID online.

* Inputs x = (θd, θ, e, 1), rad (the 1 is the bias), with e = θd − θ.
* Hidden layer: o = tanh(Wi·x), five nodes.
* Output layer: K = k_max ⊙ g(Wo·o), g(z) = (1 + tanh z)/2 ∈ (0, 1), so the
  gains Kp, Ki, Kd are positive and at most kp_max, ki_max, kd_max.
* Incremental PID, e1 and e2 the errors one and two periods back::

      Δu = Kp·(e − e1) + Ki·e·dt + Kd·(e − 2·e1 + e2)/dt
      u  = clip(u_prev + Δu, −u_limit_kpa, u_limit_kpa)

* Learning: gradient descent on E = e²/2 with learning rate ``eta`` and
  momentum ``alpha``, the plant's Jacobian ∂θ/∂u replaced by its sign, +1
  (more chamber-A pressure flexes). So ∂E/∂K_j = −e·∂u/∂K_j, back-propagated
  through the output sigmoid and the hidden tanh.

Known behaviour, kept because it is the textbook algorithm: the Ki gradient is
−e²·dt ≤ 0, so Ki only grows, and sensor noise correlates e with its
differences, so Kp and Kd creep up too. The ``*_max`` bounds are therefore
the gains the loop drifts towards and were chosen stable at their maxima.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from pamcore.controllers.base import Controller, pack_split
from pamcore.controllers.setup import ControllerSetup
from pamcore.exceptions import require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import CHAMBER_A_MAX_KPA, N_FINGERS

N_IN = 4
"""Inputs: θd, θ, e and a constant 1 (bias)."""
N_HIDDEN = 5
N_OUT = 3
"""Outputs: Kp, Ki, Kd."""
N_WI = N_HIDDEN * N_IN
N_WO = N_OUT * N_HIDDEN

# State columns, shape (5, N_STATE). Weight matrices are stored row-major:
# Wi[h, k] at WI + h·N_IN + k, Wo[j, h] at WO + j·N_HIDDEN + h.
WI = 0
WO = WI + N_WI
WI_PREV = WO + N_WO  # the weights one period back, for the momentum term
WO_PREV = WI_PREV + N_WI
E1 = WO_PREV + N_WO  # e one period back, rad
E2 = E1 + 1  # e two periods back, rad
U_PREV = E2 + 1  # the previous command, kPa
STARTED = U_PREV + 1  # 1 once the finger has had its first valid period
N_STATE = STARTED + 1

# Parameter columns, shape (5, N_PARAMS); the initial weights follow HEADER
# (Wi then Wo, as in the state), so a numerical fault can restore them.
KP_MAX = 0
KI_MAX = 1
KD_MAX = 2
ETA = 3
ALPHA = 4
U_LIMIT = 5
W_LIMIT = 6
HEADER = 7
N_PARAMS = HEADER + N_WI + N_WO


@dataclass(frozen=True)
class BpnnSettings:
    """Settings of the BP-PID, tuned on the paper twin (passive 400 s and PaperSine 100 s).

    Attributes:
        kp_max: the largest Kp the network can output, kPa/rad.
        ki_max: the largest Ki, kPa/(rad·s).
        kd_max: the largest Kd, kPa·s/rad.
        eta: learning rate of the gradient descent (per unit of the gradient
            of e²/2 with respect to the weights; dimensionless in practice).
        alpha: momentum factor, in [0, 1).
        u_limit_kpa: bound on the signed command, kPa of chamber A equivalent.
        weight_limit: bound on every weight's magnitude; beyond a few units the
            tanh and sigmoid are saturated anyway, so the bound changes nothing
            useful and keeps the weights (and so the kernel) finite for ever.
    """

    kp_max: float = 400.0
    ki_max: float = 600.0
    kd_max: float = 4.0
    eta: float = 0.02
    alpha: float = 0.05
    u_limit_kpa: float = CHAMBER_A_MAX_KPA
    weight_limit: float = 10.0

    def __post_init__(self) -> None:
        require_finite_in_range("kp_max", self.kp_max, 0.0, 1e5)
        require_finite_in_range("ki_max", self.ki_max, 0.0, 1e5)
        require_finite_in_range("kd_max", self.kd_max, 0.0, 1e4)
        require_finite_in_range("eta", self.eta, 0.0, 1e3)
        require_finite_in_range("alpha", self.alpha, 0.0, 1.0, high_inclusive=False)
        require_finite_in_range("u_limit_kpa", self.u_limit_kpa, 0.0, 1e4, low_inclusive=False)
        require_finite_in_range("weight_limit", self.weight_limit, 0.0, 1e3, low_inclusive=False)


@njit(cache=True)
def _restore(p: FloatArray, w: FloatArray) -> None:
    """Back to the initial weights with no command and no error history."""
    for k in range(N_WI + N_WO):
        w[WI + k] = p[HEADER + k]
        w[WI_PREV + k] = p[HEADER + k]
    w[E1] = 0.0
    w[E2] = 0.0
    w[U_PREV] = 0.0
    w[STARTED] = 0.0


@njit(cache=True)
def bpnn_kernel(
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
    """The BP-PID for five fingers (the kernel convention of :mod:`pamcore.controllers.base`)."""
    x = np.empty(N_IN)
    net_h = np.empty(N_HIDDEN)
    o = np.empty(N_HIDDEN)
    net_o = np.empty(N_OUT)
    gains = np.empty(N_OUT)
    epid = np.empty(N_OUT)
    delta_o = np.empty(N_OUT)
    for i in range(theta.shape[0]):
        if not valid[i]:
            continue  # leave the finger's weights and history as they were
        p = params[i]
        w = state[i]
        e = yd[i] - theta[i]
        if w[STARTED] == 0.0:
            # No error history yet: pretend the error has been e all along, so
            # the first period has no derivative kick (which, clipped, would
            # leave u stuck at a limit instead of telescoping away).
            w[E1] = e
            w[E2] = e
            w[STARTED] = 1.0
        e1 = w[E1]
        e2 = w[E2]

        # Forward pass.
        x[0] = yd[i]
        x[1] = theta[i]
        x[2] = e
        x[3] = 1.0
        for h in range(N_HIDDEN):
            s = 0.0
            for k in range(N_IN):
                s += w[WI + h * N_IN + k] * x[k]
            net_h[h] = s
            o[h] = math.tanh(s)
        for j in range(N_OUT):
            s = 0.0
            for h in range(N_HIDDEN):
                s += w[WO + j * N_HIDDEN + h] * o[h]
            net_o[j] = s
            gains[j] = p[KP_MAX + j] * 0.5 * (1.0 + math.tanh(s))

        # Incremental PID; ∂u/∂K_j is epid_j.
        epid[0] = e - e1
        epid[1] = e * dt
        epid[2] = (e - 2.0 * e1 + e2) / dt
        du = gains[0] * epid[0] + gains[1] * epid[1] + gains[2] * epid[2]
        u = min(max(w[U_PREV] + du, -p[U_LIMIT]), p[U_LIMIT])

        # Backward pass: −∂E/∂net_o_j = e·sign(∂θ/∂u)·epid_j·k_max_j·g'(net_o_j),
        # with sign = +1 and g'(z) = (1 − tanh² z)/2.
        for j in range(N_OUT):
            t = math.tanh(net_o[j])
            delta_o[j] = e * epid[j] * p[KP_MAX + j] * 0.5 * (1.0 - t * t)
        eta = p[ETA]
        alpha = p[ALPHA]
        lim = p[W_LIMIT]
        # Hidden deltas first: they need the output weights before this update.
        for h in range(N_HIDDEN):
            back = 0.0
            for j in range(N_OUT):
                back += delta_o[j] * w[WO + j * N_HIDDEN + h]
            delta_h = back * (1.0 - o[h] * o[h])
            for k in range(N_IN):
                c = WI + h * N_IN + k
                old = w[c]
                new = old + eta * delta_h * x[k] + alpha * (old - w[WI_PREV - WI + c])
                w[WI_PREV - WI + c] = old
                w[c] = min(max(new, -lim), lim)
        for j in range(N_OUT):
            for h in range(N_HIDDEN):
                c = WO + j * N_HIDDEN + h
                old = w[c]
                new = old + eta * delta_o[j] * o[h] + alpha * (old - w[WO_PREV - WO + c])
                w[WO_PREV - WO + c] = old
                w[c] = min(max(new, -lim), lim)

        # With finite inputs and clamped weights nothing here can overflow but
        # a vanishing dt; if anything is non-finite all the same, start this
        # finger afresh and send the safe command rather than propagate it.
        ok = math.isfinite(u)
        for k in range(N_WI + N_WO):
            ok = ok and math.isfinite(w[WI + k])
        if not ok:
            _restore(p, w)
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            continue
        w[E2] = e1
        w[E1] = e
        w[U_PREV] = u
        out[i, 0] = u
        out[i, 1] = 0.0


def initial_weights(seed: int) -> FloatArray:
    """``(5, N_WI + N_WO)`` initial weights, uniform in [−0.5, 0.5], Wi then Wo per finger."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5, 0.5, (N_FINGERS, N_WI + N_WO))


def pack_bpnn(settings: BpnnSettings, weights: FloatArray) -> FloatArray:
    """The kernel's ``(5, N_PARAMS)`` parameter array."""
    s = settings
    p = np.zeros((N_FINGERS, N_PARAMS))
    p[:, KP_MAX] = s.kp_max
    p[:, KI_MAX] = s.ki_max
    p[:, KD_MAX] = s.kd_max
    p[:, ETA] = s.eta
    p[:, ALPHA] = s.alpha
    p[:, U_LIMIT] = s.u_limit_kpa
    p[:, W_LIMIT] = s.weight_limit
    p[:, HEADER:] = weights
    return p


def make_bpnn(setup: ControllerSetup, settings: BpnnSettings | None = None) -> Controller:
    """The BP neural-network PID, ``bpnn``, with weights drawn from ``setup.seed``.

    Like the PIDs it uses the model only for the chamber split.
    """
    s = settings or BpnnSettings()
    weights = np.clip(initial_weights(setup.seed), -s.weight_limit, s.weight_limit)
    state = np.zeros((N_FINGERS, N_STATE))
    state[:, WI : WI + N_WI + N_WO] = weights
    state[:, WI_PREV : WI_PREV + N_WI + N_WO] = weights  # no momentum to start with
    return Controller(
        "bpnn",
        bpnn_kernel,
        pack_bpnn(s, weights),
        state,
        pack_split(setup.model, setup.limits),
    )

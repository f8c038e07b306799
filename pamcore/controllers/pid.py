"""Plain positional PID, the paper's baseline (Section 1: "simple PID control methods").

Per finger, on the angle error e = θd − θ (rad) and its rate ė = θ̇d − θ̇ (rad/s)::

    u = kp·e + ki·∫e dt + kd·ė          (kPa of chamber A equivalent)

with anti-windup by clamping the integral term so that ``|ki·∫e| <= i_limit_kpa``.
There is deliberately no model feed-forward: this is the textbook baseline the
adaptive controllers are compared with, so everything the plant needs to hold
an angle (the PAM's and the finger's stiffness) has to come from the integral.

:func:`pid_law` is the one PID update, shared with the fuzzy self-tuning PID
(:mod:`pamcore.controllers.fuzzy_pid`), which only changes the gains per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from pamcore.controllers.base import Controller, pack_split
from pamcore.controllers.setup import ControllerSetup
from pamcore.exceptions import require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import CHAMBER_A_MAX_KPA, N_FINGERS

# Parameter columns, shape (5, N_PARAMS).
KP = 0
KI = 1
KD = 2
I_LIMIT = 3
N_PARAMS = 4

# State columns, shape (5, N_STATE).
INTEGRAL = 0  # the integral term ∫ki·e dt, kPa
N_STATE = 1


@dataclass(frozen=True)
class PidSettings:
    """Gains of the plain PID, tuned on the paper twin (passive 400 s and PaperSine 100 s).

    Attributes:
        kp: proportional gain, kPa/rad.
        ki: integral gain, kPa/(rad·s).
        kd: derivative gain, kPa·s/rad.
        i_limit_kpa: anti-windup bound on the integral's contribution ``|ki·∫e|``,
            kPa; the default is chamber A's limit, the most the integral can
            usefully ask for.
    """

    kp: float = 250.0
    ki: float = 400.0
    kd: float = 8.0
    i_limit_kpa: float = CHAMBER_A_MAX_KPA

    def __post_init__(self) -> None:
        require_finite_in_range("kp", self.kp, 0.0, 1e5)
        require_finite_in_range("ki", self.ki, 0.0, 1e5)
        require_finite_in_range("kd", self.kd, 0.0, 1e4)
        require_finite_in_range("i_limit_kpa", self.i_limit_kpa, 0.0, 1e4)


@njit(cache=True)
def pid_law(
    integral_kpa: float,
    e: float,
    de: float,
    kp: float,
    ki: float,
    kd: float,
    i_limit_kpa: float,
    dt: float,
) -> tuple[float, float]:
    """One positional PID step with a clamped integral term.

    The integral is kept as its contribution to the command, ``∫ki·e dt`` in
    kPa, rather than as ``∫e dt``: for a constant ki the two are the same law,
    but when a tuner changes ki every period (the fuzzy PID) the stored term
    does not jump with it, so the command stays bumpless instead of chattering
    by ``Δki·∫e``. Clamping it to ``±i_limit_kpa`` is the anti-windup.

    Args:
        integral_kpa: the integral term so far, kPa.
        e, de: error (rad) and its rate (rad/s).
        kp, ki, kd: gains, kPa/rad, kPa/(rad·s), kPa·s/rad (all >= 0).
        i_limit_kpa: bound on the integral term, kPa.
        dt: control period, s.

    Returns:
        The updated integral term (kPa) and the command ``u`` (kPa).
    """
    # Forward Euler, then clamp: the bound is in kPa, so it means the same
    # whatever ki is, and a ki of 0 simply holds the term.
    integral_kpa = min(max(integral_kpa + ki * e * dt, -i_limit_kpa), i_limit_kpa)
    u = kp * e + integral_kpa + kd * de
    return integral_kpa, u


@njit(cache=True)
def pid_kernel(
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
    """The PID for five fingers (the kernel convention of :mod:`pamcore.controllers.base`)."""
    for i in range(theta.shape[0]):
        if not valid[i]:
            continue  # leave the finger's integral as it was
        p = params[i]
        e = yd[i] - theta[i]
        de = yd_dot[i] - omega[i]
        integral, u = pid_law(state[i, INTEGRAL], e, de, p[KP], p[KI], p[KD], p[I_LIMIT], dt)
        state[i, INTEGRAL] = integral
        out[i, 0] = u
        out[i, 1] = 0.0


def pack_pid(settings: PidSettings) -> FloatArray:
    """The kernel's ``(5, N_PARAMS)`` parameter array: the same gains on every finger."""
    p = np.zeros((N_FINGERS, N_PARAMS))
    p[:, KP] = settings.kp
    p[:, KI] = settings.ki
    p[:, KD] = settings.kd
    p[:, I_LIMIT] = settings.i_limit_kpa
    return p


def make_pid(setup: ControllerSetup, settings: PidSettings | None = None) -> Controller:
    """The plain PID baseline, ``pid``.

    Only the chamber split uses ``setup`` (its nominal model's B ratio and the
    limits): a plain PID knows nothing of the plant.
    """
    s = settings or PidSettings()
    return Controller(
        "pid",
        pid_kernel,
        pack_pid(s),
        np.zeros((N_FINGERS, N_STATE)),
        pack_split(setup.model, setup.limits),
    )

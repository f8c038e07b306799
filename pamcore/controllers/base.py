"""One interface for every controller, and the signed-command → chambers split.

A controller's numerics live in a compiled *kernel* with one signature, so the
same code runs in the closed-loop simulator's compiled loop and, step by step,
in the hardware control loop::

    kernel(params, state, valid, theta, omega, yd, yd_dot, yd_ddot, dt, out)

``params`` and ``state`` are ``(5, n)`` arrays the controller packs; ``valid``
masks fingers whose inputs are finite (the kernel must leave invalid fingers'
state untouched); angles rad, velocities rad/s, accelerations rad/s², dt s.
``out`` is ``(5, 2)``: column 0 the signed command in kPa of chamber A
equivalent (positive flexes, negative extends), column 1 a co-contraction
pressure the controller asks for (kPa, 0 for most).

:func:`split_command` then turns it into chamber pressures within the limits.
"""

from __future__ import annotations

import math
from abc import ABC
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from pamcore.exceptions import require_finite_in_range
from pamcore.model import FloatArray, PamModel
from pamcore.parameters import CHAMBER_A_MAX_KPA, CHAMBER_B_MAX_KPA, N_FINGERS

# Columns of the split array, shape (5, N_SPLIT).
SPLIT_MAX_A = 0
SPLIT_MAX_B = 1
SPLIT_BIAS = 2
SPLIT_B_RATIO = 3
N_SPLIT = 4


@dataclass(frozen=True)
class ChamberLimits:
    """Pressure limits of the chambers and the bias both keep, kPa gauge."""

    max_a_kpa: float = CHAMBER_A_MAX_KPA
    max_b_kpa: float = CHAMBER_B_MAX_KPA
    bias_kpa: float = 0.5

    def __post_init__(self) -> None:
        require_finite_in_range("max_a_kpa", self.max_a_kpa, 0.0, CHAMBER_A_MAX_KPA)
        require_finite_in_range("max_b_kpa", self.max_b_kpa, 0.0, CHAMBER_B_MAX_KPA)
        require_finite_in_range("bias_kpa", self.bias_kpa, 0.0, min(self.max_a_kpa, self.max_b_kpa))


def pack_split(model: PamModel, limits: ChamberLimits) -> FloatArray:
    """The ``(5, N_SPLIT)`` array :func:`split_command` reads.

    The B ratio converts kPa of chamber A into the chamber-B pressure giving
    the same moment, so a signed command means the same torque either way.
    """
    s = np.zeros((N_FINGERS, N_SPLIT))
    s[:, SPLIT_MAX_A] = limits.max_a_kpa
    s[:, SPLIT_MAX_B] = limits.max_b_kpa
    s[:, SPLIT_BIAS] = limits.bias_kpa
    s[:, SPLIT_B_RATIO] = model.torque_a_n_m_per_kpa / model.torque_b_n_m_per_kpa
    return s


@njit(cache=True)
def split_command(
    split: FloatArray,
    valid: np.ndarray,
    command: FloatArray,
    pressure_a: FloatArray,
    pressure_b: FloatArray,
) -> None:
    """Signed command → chamber pressures, each within ``[0, max]``.

    Flexion goes to A, extension to B; both keep only the bias unless the
    controller asks for co-contraction. An invalid finger or a non-finite
    command vents both chambers: the safe command.
    """
    for i in range(command.shape[0]):
        u = command[i, 0]
        cc = command[i, 1]
        if not valid[i] or not math.isfinite(u) or not math.isfinite(cc):
            pressure_a[i] = 0.0
            pressure_b[i] = 0.0
            continue
        cc = max(cc, 0.0)
        bias = split[i, SPLIT_BIAS]
        a = bias + cc + max(u, 0.0)
        b = bias + (cc + max(-u, 0.0)) * split[i, SPLIT_B_RATIO]
        pressure_a[i] = min(a, split[i, SPLIT_MAX_A])
        pressure_b[i] = min(b, split[i, SPLIT_MAX_B])


@njit(cache=True)
def finite_inputs(
    theta: FloatArray,
    omega: FloatArray,
    yd: FloatArray,
    yd_dot: FloatArray,
    yd_ddot: FloatArray,
    valid: np.ndarray,
) -> None:
    """Mark the fingers whose five inputs are all finite."""
    for i in range(theta.shape[0]):
        valid[i] = (
            math.isfinite(theta[i])
            and math.isfinite(omega[i])
            and math.isfinite(yd[i])
            and math.isfinite(yd_dot[i])
            and math.isfinite(yd_ddot[i])
        )


Kernel = Callable[..., None]


@dataclass
class Controller(ABC):
    """A controller for five fingers: a kernel with its packed parameters and state.

    Subclasses fill ``kernel``, ``params`` and ``initial_state``; :meth:`step`
    is the same for all.
    """

    name: str
    kernel: Kernel
    params: FloatArray
    initial_state: FloatArray
    split: FloatArray
    state: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        self.state = self.initial_state.copy()
        self._valid = np.zeros(N_FINGERS, dtype=np.bool_)
        self._out = np.zeros((N_FINGERS, 2))

    def reset(self) -> None:
        """Forget everything learnt: back to the initial state."""
        self.state[:] = self.initial_state

    def step(
        self,
        theta_rad: FloatArray,
        omega_rad_s: FloatArray,
        theta_d_rad: FloatArray,
        omega_d_rad_s: FloatArray,
        alpha_d_rad_s2: FloatArray,
        dt_s: float,
    ) -> tuple[FloatArray, FloatArray]:
        """One control period: measured and desired state → chamber A and B pressures, kPa.

        Fingers with a non-finite input get the safe command (both vented) and
        their learnt state is left as it was.
        """
        th, om, yd, yd_dot, yd_ddot = (
            np.ascontiguousarray(a, dtype=np.float64)
            for a in (theta_rad, omega_rad_s, theta_d_rad, omega_d_rad_s, alpha_d_rad_s2)
        )
        finite_inputs(th, om, yd, yd_dot, yd_ddot, self._valid)
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            self._valid[:] = False
        self.kernel(
            self.params, self.state, self._valid, th, om, yd, yd_dot, yd_ddot, dt_s, self._out
        )
        pa = np.zeros(N_FINGERS)
        pb = np.zeros(N_FINGERS)
        split_command(self.split, self._valid, self._out, pa, pb)
        return pa, pb

"""Self-tuning fuzzy PID, one of the paper's comparison controllers (Section 4.3, Figure 17).

The classic scheme: a fuzzy inference on the error and its rate adjusts the
three PID gains every period, then the plain positional PID law of
:mod:`pamcore.controllers.pid` (same integral clamp) computes the command.

Per finger, each period:

1. Normalise and clip: E = clip(e / e_scale_rad, −3, 3),
   EC = clip(ė / de_scale_rad_s, −3, 3), with e = θd − θ (rad) and
   ė = θ̇d − θ̇ (rad/s).
2. Fuzzify on seven triangular sets NB, NM, NS, ZO, PS, PM, PB centred at
   −3 … 3 with half-width 1; NB and PB saturate (shoulders) beyond ±3.
3. Infer with the standard 7×7 rule tables (:data:`DKP_RULES`,
   :data:`DKI_RULES`, :data:`DKD_RULES`; rows E, columns EC), the product as
   the AND, each rule's consequent a singleton at its value in −3 … 3.
4. Defuzzify by the weighted average of the singletons (their centroid).
5. Kp = max(kp0 + dkp_range·ΔKp/3, 0), likewise Ki and Kd.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from pamcore.controllers.base import Controller, pack_split
from pamcore.controllers.pid import pid_law
from pamcore.controllers.setup import ControllerSetup
from pamcore.exceptions import require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import CHAMBER_A_MAX_KPA, N_FINGERS

N_SETS = 7
"""Fuzzy sets per variable: NB, NM, NS, ZO, PS, PM, PB."""
UNIVERSE = 3.0
"""The normalised universe of discourse is [−3, 3]; sets are centred on its integers."""

NB, NM, NS, ZO, PS, PM, PB = -3, -2, -1, 0, 1, 2, 3

# The standard self-tuning fuzzy-PID rule tables (e.g. Liu Jinkun, "Advanced PID
# control and its MATLAB simulation"): rows are the error E (NB … PB), columns
# its rate EC (NB … PB). The reasoning behind them: a large error wants a large
# Kp for speed, a small Ki against windup and overshoot, and a small Kd;
# near the set point Kp eases off while Ki grows to remove the offset.
# fmt: off
DKP_RULES = np.array([
    [PB, PB, PM, PM, PS, ZO, ZO],
    [PB, PB, PM, PS, PS, ZO, NS],
    [PM, PM, PM, PS, ZO, NS, NS],
    [PM, PM, PS, ZO, NS, NM, NM],
    [PS, PS, ZO, NS, NS, NM, NM],
    [PS, ZO, NS, NM, NM, NM, NB],
    [ZO, ZO, NM, NM, NM, NB, NB],
], dtype=np.int64)
DKI_RULES = np.array([
    [NB, NB, NM, NM, NS, ZO, ZO],
    [NB, NB, NM, NS, NS, ZO, ZO],
    [NB, NM, NS, NS, ZO, PS, PS],
    [NM, NM, NS, ZO, PS, PM, PM],
    [NM, NS, ZO, PS, PS, PM, PB],
    [ZO, ZO, PS, PS, PM, PB, PB],
    [ZO, ZO, PS, PM, PM, PB, PB],
], dtype=np.int64)
DKD_RULES = np.array([
    [PS, NS, NB, NB, NB, NM, PS],
    [PS, NS, NB, NM, NM, NS, ZO],
    [ZO, NS, NM, NM, NS, NS, ZO],
    [ZO, NS, NS, NS, NS, NS, ZO],
    [ZO, ZO, ZO, ZO, ZO, ZO, ZO],
    [PB, PS, PS, PS, PS, PS, PB],
    [PB, PM, PM, PM, PS, PS, PB],
], dtype=np.int64)
# fmt: on

# Parameter columns, shape (5, N_PARAMS); the three rule tables follow HEADER,
# flattened row-major, N_SETS² values each.
KP0 = 0
KI0 = 1
KD0 = 2
DKP = 3
DKI = 4
DKD = 5
E_SCALE = 6
DE_SCALE = 7
I_LIMIT = 8
HEADER = 9
TABLE_KP = HEADER
TABLE_KI = HEADER + N_SETS * N_SETS
TABLE_KD = HEADER + 2 * N_SETS * N_SETS
N_PARAMS = HEADER + 3 * N_SETS * N_SETS

# State columns, shape (5, N_STATE): the integral, and the gains last used (for
# inspection and telemetry; the kernel recomputes them every period).
INTEGRAL = 0  # the integral term ∫ki·e dt, kPa (see pid_law)
GAIN_KP = 1  # kPa/rad
GAIN_KI = 2  # kPa/(rad·s)
GAIN_KD = 3  # kPa·s/rad
N_STATE = 4


@dataclass(frozen=True)
class FuzzyPidSettings:
    """Settings of the fuzzy PID, tuned on the paper twin (passive 400 s and PaperSine 100 s).

    The base gains are the plain PID's defaults, so the comparison shows what
    the fuzzy tuner adds. The ranges are wide (about ±75 % of Kp and Ki, ±50 %
    of Kd at PB/NB) and the scales spread the errors the twin shows (up to a
    few tenths of a radian, and of a radian per second) over the whole
    universe, so the tuner has room to act; with narrower settings it was a
    plain PID in all but name.

    Attributes:
        kp0, ki0, kd0: base gains, kPa/rad, kPa/(rad·s), kPa·s/rad.
        dkp_range, dki_range, dkd_range: the change of each gain at a rule
            output of ±3 (PB/NB), same units as the gain.
        e_scale_rad: error that maps to one unit of the normalised universe,
            rad (so ±3·e_scale_rad is "big").
        de_scale_rad_s: error rate that maps to one unit, rad/s.
        i_limit_kpa: anti-windup bound on ``|ki·∫e|``, kPa.
    """

    kp0: float = 250.0
    ki0: float = 400.0
    kd0: float = 8.0
    dkp_range: float = 190.0
    dki_range: float = 300.0
    dkd_range: float = 4.0
    e_scale_rad: float = 0.1
    de_scale_rad_s: float = 0.5
    i_limit_kpa: float = CHAMBER_A_MAX_KPA

    def __post_init__(self) -> None:
        require_finite_in_range("kp0", self.kp0, 0.0, 1e5)
        require_finite_in_range("ki0", self.ki0, 0.0, 1e5)
        require_finite_in_range("kd0", self.kd0, 0.0, 1e4)
        require_finite_in_range("dkp_range", self.dkp_range, 0.0, 1e5)
        require_finite_in_range("dki_range", self.dki_range, 0.0, 1e5)
        require_finite_in_range("dkd_range", self.dkd_range, 0.0, 1e4)
        require_finite_in_range("e_scale_rad", self.e_scale_rad, 0.0, 10.0, low_inclusive=False)
        require_finite_in_range(
            "de_scale_rad_s", self.de_scale_rad_s, 0.0, 100.0, low_inclusive=False
        )
        require_finite_in_range("i_limit_kpa", self.i_limit_kpa, 0.0, 1e4)


@njit(cache=True)
def membership(x: float, k: int) -> float:
    """Degree of ``x`` (normalised, in [−3, 3]) in set ``k`` (0 = NB … 6 = PB)."""
    centre = k - UNIVERSE
    if k == 0 and x <= centre:
        return 1.0  # NB's left shoulder
    if k == N_SETS - 1 and x >= centre:
        return 1.0  # PB's right shoulder
    return max(0.0, 1.0 - abs(x - centre))


@njit(cache=True)
def fuzzy_gain_changes(p: FloatArray, e_n: float, de_n: float) -> tuple[float, float, float]:
    """ΔKp, ΔKi, ΔKd in [−3, 3] from one finger's params row and normalised E, EC.

    Product AND, singleton consequents, weighted-average defuzzification. With
    half-width-1 triangles at most two sets per input fire, so this is a
    bilinear interpolation of the tables; looping over all 49 rules keeps the
    textbook form and costs nothing at 100 Hz.
    """
    num_kp = 0.0
    num_ki = 0.0
    num_kd = 0.0
    den = 0.0
    for r in range(N_SETS):
        mu_e = membership(e_n, r)
        if mu_e == 0.0:
            continue
        for c in range(N_SETS):
            w = mu_e * membership(de_n, c)
            if w == 0.0:
                continue
            j = r * N_SETS + c
            num_kp += w * p[TABLE_KP + j]
            num_ki += w * p[TABLE_KI + j]
            num_kd += w * p[TABLE_KD + j]
            den += w
    if den <= 0.0:  # cannot happen for clipped inputs; keep the base gains if it does
        return 0.0, 0.0, 0.0
    return num_kp / den, num_ki / den, num_kd / den


@njit(cache=True)
def fuzzy_pid_kernel(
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
    """The fuzzy PID for five fingers (the kernel convention of :mod:`pamcore.controllers.base`)."""
    for i in range(theta.shape[0]):
        if not valid[i]:
            continue  # leave the finger's integral and gains as they were
        p = params[i]
        e = yd[i] - theta[i]
        de = yd_dot[i] - omega[i]
        e_n = min(max(e / p[E_SCALE], -UNIVERSE), UNIVERSE)
        de_n = min(max(de / p[DE_SCALE], -UNIVERSE), UNIVERSE)
        d_kp, d_ki, d_kd = fuzzy_gain_changes(p, e_n, de_n)
        # Negative gains would turn the loop's feedback positive: clamp at 0.
        kp = max(p[KP0] + p[DKP] * d_kp / UNIVERSE, 0.0)
        ki = max(p[KI0] + p[DKI] * d_ki / UNIVERSE, 0.0)
        kd = max(p[KD0] + p[DKD] * d_kd / UNIVERSE, 0.0)
        integral, u = pid_law(state[i, INTEGRAL], e, de, kp, ki, kd, p[I_LIMIT], dt)
        state[i, INTEGRAL] = integral
        state[i, GAIN_KP] = kp
        state[i, GAIN_KI] = ki
        state[i, GAIN_KD] = kd
        out[i, 0] = u
        out[i, 1] = 0.0


def pack_fuzzy_pid(settings: FuzzyPidSettings) -> FloatArray:
    """The kernel's ``(5, N_PARAMS)`` parameter array: settings, then the three tables."""
    s = settings
    p = np.zeros((N_FINGERS, N_PARAMS))
    p[:, KP0] = s.kp0
    p[:, KI0] = s.ki0
    p[:, KD0] = s.kd0
    p[:, DKP] = s.dkp_range
    p[:, DKI] = s.dki_range
    p[:, DKD] = s.dkd_range
    p[:, E_SCALE] = s.e_scale_rad
    p[:, DE_SCALE] = s.de_scale_rad_s
    p[:, I_LIMIT] = s.i_limit_kpa
    # The tables travel in params rather than as compiled-in globals, so the
    # kernel stays generic and the cached machine code never holds stale rules.
    n = N_SETS * N_SETS
    p[:, TABLE_KP : TABLE_KP + n] = DKP_RULES.ravel()
    p[:, TABLE_KI : TABLE_KI + n] = DKI_RULES.ravel()
    p[:, TABLE_KD : TABLE_KD + n] = DKD_RULES.ravel()
    return p


def make_fuzzy_pid(setup: ControllerSetup, settings: FuzzyPidSettings | None = None) -> Controller:
    """The self-tuning fuzzy PID, ``fuzzy-pid``.

    Like the plain PID it uses ``setup`` only for the chamber split.
    """
    s = settings or FuzzyPidSettings()
    state = np.zeros((N_FINGERS, N_STATE))
    state[:, GAIN_KP] = s.kp0
    state[:, GAIN_KI] = s.ki0
    state[:, GAIN_KD] = s.kd0
    return Controller(
        "fuzzy-pid",
        fuzzy_pid_kernel,
        pack_fuzzy_pid(s),
        state,
        pack_split(setup.model, setup.limits),
    )

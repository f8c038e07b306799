"""Loop margins of pamdash's controller on the linearised worn PAM, nominal and off-nominal.

Per finger, the loop L(s) = C(s)·P(s) with

    C(s) = kp + ki/s + kd·s/(1 + s·τ_o)                 (PI, derivative on the observer)
    P(s) = k_A·e^(−1.5·T·s) / ((J s² + c s + K)(τ_v s + 1)(τ_vent s + 1))

J the PAM's and the finger's inertia, c their damping, K the PAM's and the finger's
stiffness, τ_v and τ_vent the valve's and the (slower, venting) chamber's time
constants, T the control period (one period of computation delay plus half a period of
zero-order hold), τ_o ≈ 0.02 s the observer's lag on the velocity. Printed: the
crossover, the phase margin and the gain margin, for the paper twin and for the corners
of the robustness family (``pamcore.robustness``) that cost most margin.

Run: ``.venv/bin/python benchmarks/control_margins.py``; the figures are in docs/control.md.
"""

from __future__ import annotations

import numpy as np

from pamcore.controllers.pamdash import PamdashSettings
from pamcore.parameters import FINGERS
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig

PERIOD_S = 0.01
OBSERVER_LAG_S = 0.02


def margins(
    plant: PlantConfig, finger: int, lag: float = 1.0, damping: float = 1.0, stiffness: float = 1.0
) -> tuple[float, float, float]:
    """(crossover rad/s, phase margin °, gain margin dB) with the given scalings."""
    s_ = PamdashSettings()
    m = pam_model(plant)
    f = plant.fingers[finger]
    inertia = m.mass_length2_kg_m2[finger] / 20.0 + f.finger_inertia_kg_m2
    c = (m.damping_n_m_s_rad[finger] + f.finger_damping_n_m_s_rad) * damping
    k = m.linear_stiffness_n_m_rad[finger] + f.finger_flexion_stiffness_n_m_rad * stiffness
    w = np.logspace(-2, 3, 40_000)
    s = 1j * w
    ctrl = s_.kp + s_.ki / s + s_.kd * s / (1.0 + s * OBSERVER_LAG_S)
    lags = (f.valve_time_constant_s * lag * s + 1.0) * (f.vent_time_constant_s * lag * s + 1.0)
    loop = ctrl * m.torque_a_n_m_per_kpa[finger] * np.exp(-1.5 * PERIOD_S * s)
    loop /= (inertia * s**2 + c * s + k) * lags
    mag = np.abs(loop)
    phase = np.unwrap(np.angle(loop))
    cross = np.flatnonzero(np.diff(np.sign(mag - 1.0)))[-1]
    turn = np.flatnonzero(np.diff(np.sign(phase + np.pi)))
    gain_margin = float(-20.0 * np.log10(mag[turn].max())) if turn.size else float("inf")
    return float(w[cross]), float(180.0 + np.degrees(phase[cross])), gain_margin


def main() -> None:
    plant = PlantConfig.paper_twin()
    cases = {
        "paper twin": {},
        "time constants x2": {"lag": 2.0},
        "damping x0.5": {"damping": 0.5},
        "finger stiffness x3": {"stiffness": 3.0},
        "time constants x2, damping x0.5": {"lag": 2.0, "damping": 0.5},
    }
    print(f"{'case':<34}{'finger':<8}{'crossover':>12}{'phase margin':>14}{'gain margin':>13}")
    for name, scale in cases.items():
        for i, finger in enumerate(FINGERS):
            wc, pm, gm = margins(plant, i, **scale)
            print(f"{name:<34}{finger:<8}{wc:>8.1f} rad/s{pm:>11.0f} °{gm:>10.1f} dB")


if __name__ == "__main__":
    main()

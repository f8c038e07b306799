"""What a controller is built from: the nominal model, the desired motion, settings."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pamcore.controllers.base import ChamberLimits
from pamcore.exceptions import ParameterError
from pamcore.model import FloatArray, PamModel
from pamcore.parameters import N_FINGERS, table2_arrays


def _table2_flexion() -> FloatArray:
    return table2_arrays()[0]


def _table2_extension() -> FloatArray:
    return table2_arrays()[1]


@dataclass(frozen=True)
class ControllerSetup:
    """Inputs shared by every controller factory.

    Attributes:
        model: the controller's nominal Eq. (21) model of the five PAMs (what
            the clinic knows, not the twin's hidden rig effects).
        desired_samples: ``(n, 5, 2)`` samples of (θd, θ̇d) per finger, which
            place the RBF centres (Section 3.2.1).
        nodes: hidden-layer nodes of RBF networks.
        seed: seeds every random choice a controller makes.
        limits: chamber pressure limits.
        flexion_rad, extension_rad: the patient's measured range per finger,
            for controllers that use a load model (Table 2 by default).
        hysteresis_n_m: the identified hysteresis torque per finger
            (:func:`pamcore.calibration.identify_hysteresis`); zero if unknown.
        finger_stiffness_n_m_rad: the patient's finger stiffness in flexion, identified
            at a session's start (:mod:`pamcore.hand_model`), for controllers with a
            static model; ``None``: the stiffness that stops each PAM at Table 2's reach.
    """

    model: PamModel
    desired_samples: FloatArray
    nodes: int = 10
    seed: int = 0
    limits: ChamberLimits = field(default_factory=ChamberLimits)
    flexion_rad: FloatArray = field(default_factory=_table2_flexion)
    extension_rad: FloatArray = field(default_factory=_table2_extension)
    hysteresis_n_m: FloatArray = field(default_factory=lambda: np.zeros(N_FINGERS))
    finger_stiffness_n_m_rad: FloatArray | None = None

    def __post_init__(self) -> None:
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, int) or self.nodes < 1:
            raise ParameterError("nodes", f"must be an integer >= 1, got {self.nodes!r}")
        s = np.asarray(self.desired_samples)
        if s.ndim != 3 or s.shape[1:] != (N_FINGERS, 2) or s.shape[0] < 2:
            raise ParameterError("desired_samples", f"must be (n >= 2, {N_FINGERS}, 2)")
        if not np.all(np.isfinite(s)):
            raise ParameterError("desired_samples", "must be finite (no NaN or inf)")

"""The start-up identification of the patient's hand, run by the control loop before it
tracks (:mod:`pamcore.hand_model` has the protocol and the fit; ``docs/control.md``).

The loop plays the protocol's pressures through the safety supervisor, one period at a
time, and records what was read and what the supervisor sent. At the protocol's end it
fits the hand model and builds the tracking controller from it; from the next period the
loop tracks. A pause or a reset starts the protocol over (its holds must be unbroken).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hardware.driver import SupervisedCommand
from pamcore.controllers import Controller
from pamcore.hand_model import HandModel, fit_hand_model
from pamcore.identification import ExcitationSchedule
from pamcore.model import FloatArray, PamModel
from pamcore.parameters import N_FINGERS


class StartupIdentification:
    """The protocol's state in the loop: where it is, what it read, and what comes after.

    Args:
        schedule: the protocol (:func:`pamcore.hand_model.startup_schedule`) at the loop's
            period.
        model: the controller's nominal PAM model, which the fit completes.
        build: makes the tracking controller from the identified hand.
        on_result: told the identified hand (the session stores it), in the loop's thread.
    """

    def __init__(
        self,
        schedule: ExcitationSchedule,
        model: PamModel,
        build: Callable[[HandModel], Controller],
        on_result: Callable[[HandModel], object] | None = None,
    ) -> None:
        self.schedule = schedule
        self.model = model
        self.build = build
        self.on_result = on_result
        n = schedule.t_s.shape[0]
        self._measured = np.full((n, N_FINGERS), np.nan)
        self._sent_a = np.full((n, N_FINGERS), np.nan)
        self._sent_b = np.full((n, N_FINGERS), np.nan)
        self._k = 0
        self.result: HandModel | None = None

    @property
    def periods(self) -> int:
        return int(self.schedule.t_s.shape[0])

    @property
    def done(self) -> bool:
        return self.result is not None

    @property
    def progress(self) -> float:
        """Fraction of the protocol done, 0-1."""
        return 1.0 if self.done else self._k / self.periods

    def restart(self) -> None:
        """From the beginning (after a pause or a reset); a finished protocol stays done."""
        if not self.done:
            self._k = 0
            self._measured[:] = np.nan

    def command(self) -> tuple[FloatArray, FloatArray]:
        """This period's chamber pressures, kPa, ``(5,)`` each."""
        k = min(self._k, self.periods - 1)
        return self.schedule.command_a_kpa[k].copy(), self.schedule.command_b_kpa[k].copy()

    def record(self, angles_rad: FloatArray, sent: SupervisedCommand | None) -> Controller | None:
        """This period's reading and what the supervisor sent (``None``: vented, nothing
        was sent). After the protocol's last period: fit, tell ``on_result``, and return
        the tracking controller; ``None`` before."""
        k = self._k
        self._measured[k] = angles_rad
        if sent is None:
            self._sent_a[k] = 0.0
            self._sent_b[k] = 0.0
        else:
            self._sent_a[k] = sent.pressure_a_kpa
            self._sent_b[k] = sent.pressure_b_kpa
        self._k = k + 1
        if self._k < self.periods:
            return None
        bias = float(self.schedule.command_b_kpa[0, 0])
        self.result = fit_hand_model(
            self.model, self.schedule, self._measured, self._sent_a, self._sent_b, bias
        )
        if self.on_result is not None:
            self.on_result(self.result)
        return self.build(self.result)

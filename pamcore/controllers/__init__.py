"""Controllers behind one interface (:class:`~pamcore.controllers.base.Controller`).

:data:`CONTROLLERS` maps each selectable name to its factory.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from pamcore.controllers.base import ChamberLimits, Controller
from pamcore.controllers.bpnn import make_bpnn
from pamcore.controllers.feedforward import make_rbfnno_ff
from pamcore.controllers.fuzzy_pid import make_fuzzy_pid
from pamcore.controllers.pamdash import make_pamdash
from pamcore.controllers.pid import make_pid
from pamcore.controllers.rbfnn import make_rbfnn, make_rbfnno
from pamcore.controllers.settings import SETTINGS, controller_settings
from pamcore.controllers.setup import ControllerSetup

Factory = Callable[[ControllerSetup, Any], Controller]
"""``factory(setup, settings)``: ``settings`` of the controller's own class, ``None`` for its
defaults."""

CONTROLLERS: dict[str, Factory] = {
    "rbfnno": make_rbfnno,
    "rbfnn": make_rbfnn,
    "pid": make_pid,
    "fuzzy-pid": make_fuzzy_pid,
    "bpnn": make_bpnn,
    "rbfnno-ff": make_rbfnno_ff,
    "pamdash": make_pamdash,
}
"""Every controller by name: pamdash's own (``pamdash``, the product's default), the paper's
RBFNNO (a research controller) and its baselines, and ``rbfnno-ff``."""

DEFAULT_CONTROLLER = "pamdash"
"""What the product uses unless told otherwise: the API, the dashboard and ``bench``'s
``--controller default`` (``docs/control.md``)."""


def make_controller(
    name: str, setup: ControllerSetup, overrides: Mapping[str, float] | None = None
) -> Controller:
    """Build the controller called ``name`` (``default``: :data:`DEFAULT_CONTROLLER`), with
    some of its settings changed by ``overrides`` (:func:`controller_settings`).

    Raises:
        KeyError: naming the allowed controllers, if ``name`` is not one.
        ParameterError: an override is not one of the controller's settings, or out of range.
    """
    if name == "default":
        name = DEFAULT_CONTROLLER
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; allowed: {', '.join(CONTROLLERS)}") from None
    return factory(setup, controller_settings(name, overrides) if overrides else None)


assert SETTINGS.keys() == CONTROLLERS.keys(), "every controller has its settings"

__all__ = [
    "CONTROLLERS",
    "DEFAULT_CONTROLLER",
    "SETTINGS",
    "ChamberLimits",
    "Controller",
    "ControllerSetup",
    "controller_settings",
    "make_controller",
]

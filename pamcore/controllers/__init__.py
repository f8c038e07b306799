"""Controllers behind one interface (:class:`~pamcore.controllers.base.Controller`).

:data:`CONTROLLERS` maps each selectable name to its factory.
"""

from __future__ import annotations

from collections.abc import Callable

from pamcore.controllers.base import ChamberLimits, Controller
from pamcore.controllers.bpnn import make_bpnn
from pamcore.controllers.feedforward import make_rbfnno_ff
from pamcore.controllers.fuzzy_pid import make_fuzzy_pid
from pamcore.controllers.pamdash import make_pamdash
from pamcore.controllers.pid import make_pid
from pamcore.controllers.rbfnn import make_rbfnn, make_rbfnno
from pamcore.controllers.setup import ControllerSetup

Factory = Callable[[ControllerSetup], Controller]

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


def make_controller(name: str, setup: ControllerSetup) -> Controller:
    """Build the controller called ``name`` (``default``: :data:`DEFAULT_CONTROLLER`).

    Raises:
        KeyError: naming the allowed controllers, if ``name`` is not one.
    """
    if name == "default":
        name = DEFAULT_CONTROLLER
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; allowed: {', '.join(CONTROLLERS)}") from None
    return factory(setup)


__all__ = [
    "CONTROLLERS",
    "DEFAULT_CONTROLLER",
    "ChamberLimits",
    "Controller",
    "ControllerSetup",
    "make_controller",
]

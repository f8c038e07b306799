"""Each controller's documented settings, by controller name: what ``--set NAME=VALUE`` changes.

Every settings class validates itself on construction (a :class:`ParameterError` naming the
setting and its range), so an override is applied by building a new one; a name the
controller does not have is refused here, naming the ones it has.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from pamcore.controllers.bpnn import BpnnSettings
from pamcore.controllers.feedforward import FeedforwardSettings
from pamcore.controllers.fuzzy_pid import FuzzyPidSettings
from pamcore.controllers.pamdash import PamdashSettings
from pamcore.controllers.pid import PidSettings
from pamcore.controllers.rbfnn import RbfGains
from pamcore.exceptions import ParameterError

RBF_SETTINGS = ("kp", "kd", "gamma", "q")
"""The paper's RBF settings (Section 4.3); ``gain_scale`` is not one of them."""
FEEDFORWARD_SETTINGS = ("short_pam_gamma", "leakage_per_s", "lead_s")


@dataclass(frozen=True)
class SettingsKind:
    """One controller's settings: their names, the defaults, and how an override applies.

    Attributes:
        names: the settings ``--set`` may change, in documentation order.
        defaults: builds the controller's default settings.
        apply: the defaults with some settings changed (validated by the class).
    """

    names: tuple[str, ...]
    defaults: Callable[[], Any]
    apply: Callable[[Any, Mapping[str, float]], Any]


def _flat(cls: type[Any], names: tuple[str, ...] | None = None) -> SettingsKind:
    """A plain frozen dataclass of numbers: every field (or ``names``) may be set."""
    return SettingsKind(
        names or tuple(f.name for f in fields(cls)), cls, lambda s, o: replace(s, **o)
    )


def _feedforward(settings: FeedforwardSettings, o: Mapping[str, float]) -> FeedforwardSettings:
    gains = {k: v for k, v in o.items() if k in RBF_SETTINGS}
    rest = {k: v for k, v in o.items() if k not in RBF_SETTINGS}
    return replace(settings, gains=replace(settings.gains, **gains), **rest)


SETTINGS: dict[str, SettingsKind] = {
    "rbfnno": _flat(RbfGains, RBF_SETTINGS),
    "rbfnn": _flat(RbfGains, RBF_SETTINGS),
    "pid": _flat(PidSettings),
    "fuzzy-pid": _flat(FuzzyPidSettings),
    "bpnn": _flat(BpnnSettings),
    # ``gamma`` is the 120 mm PAMs' adaptation gain; ``short_pam_gamma`` the 100 mm ones'.
    "rbfnno-ff": SettingsKind(
        (*RBF_SETTINGS, *FEEDFORWARD_SETTINGS), FeedforwardSettings, _feedforward
    ),
    "pamdash": _flat(PamdashSettings),
}
"""Every controller's settings, by the names of :data:`pamcore.controllers.CONTROLLERS`."""


def controller_settings(controller: str, overrides: Mapping[str, float]) -> Any:
    """``controller``'s default settings with ``overrides`` applied, validated.

    Raises:
        KeyError: ``controller`` is not a controller's name.
        ParameterError: an override names no setting of that controller (the message lists
            the ones it has), or its value is non-finite or outside the setting's range.
    """
    kind = SETTINGS[controller]
    unknown = [name for name in overrides if name not in kind.names]
    if unknown:
        raise ParameterError(
            unknown[0], f"no such setting of {controller}; allowed: {', '.join(kind.names)}"
        )
    for name, value in overrides.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(name, f"must be a number, got {value!r}")
    return kind.apply(kind.defaults(), {k: float(v) for k, v in overrides.items()})

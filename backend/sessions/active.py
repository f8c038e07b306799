"""Starting an active (assist-as-needed) session: its loop, checked before anything is
stored (``docs/active.md``)."""

from __future__ import annotations

import numpy as np

from backend.errors import InvalidFieldError
from backend.sessions.schemas import ActiveParameters, ControllerSettings
from backend.storage.models import Station
from hardware.active import ActiveSpec
from hardware.config import load_driver_config
from hardware.emg import EmgSourceSpec, EmgStreamError, find_emg_stream
from hardware.process import LoopSpec
from hardware.safety import SafetyLimits
from pamcore.assistance import AssistanceLaw
from pamcore.emg import EmgSettings
from pamcore.exceptions import ParameterError
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig


def _emg_spec(params: ActiveParameters) -> EmgSourceSpec | None:
    """The EMG stream, found and checked now (a 422 naming the field otherwise)."""
    if params.intent != "emg":
        return None
    e = params.emg
    if e is None:
        raise InvalidFieldError(
            "parameters.emg", "EMG intention needs the EMG stream (name or type)"
        )
    if e.name is None and e.stream_type is None:
        raise InvalidFieldError("parameters.emg.name", "give the stream's name or type")
    if e.offset_ratio > e.onset_ratio:
        raise InvalidFieldError(
            "parameters.emg.offset_ratio",
            f"{e.offset_ratio:g} is above onset_ratio {e.onset_ratio:g}",
        )
    settings = EmgSettings(
        baseline_s=e.baseline_s,
        onset_ratio=e.onset_ratio,
        offset_ratio=e.offset_ratio,
        refractory_s=e.refractory_s,
        switch_hold_s=e.switch_hold_s,
    )
    spec = EmgSourceSpec(
        name=e.name, stream_type=e.stream_type, channels=e.channels, settings=settings
    )
    try:
        find_emg_stream(spec)
    except EmgStreamError as exc:
        raise InvalidFieldError(f"parameters.emg.{exc.field}", str(exc)) from None
    return spec


def active_spec(
    station: Station,
    params: ActiveParameters,
    controller: ControllerSettings,
    flexion: np.ndarray,
    extension: np.ndarray,
) -> LoopSpec:
    """The loop of an active session, or a 422 naming what is wrong (the caller has
    checked the target against the patient's range, ``refuse_beyond_range``).

    ``flexion`` and ``extension`` are the patient's newest range, rad: the supervisor
    holds the hand inside it.
    """
    target = np.zeros(N_FINGERS)
    for name in params.fingers:
        target[FINGERS.index(name)] = params.target_rad
    a = params.assistance
    try:
        law = AssistanceLaw(
            forgetting=a.forgetting,
            error_gain=a.error_gain,
            tolerance=a.tolerance,
            initial=a.initial,
        )
    except ParameterError as exc:
        raise InvalidFieldError(f"parameters.assistance.{exc.field}", exc.problem) from None
    model = pam_model(PlantConfig.paper_twin())
    active = ActiveSpec.on_model(
        model,
        target,
        params.repetitions,
        movement_s=params.movement_s,
        hold_s=params.hold_s,
        start_after_s=params.start_after_s,
        flex_threshold_rad=params.flex_threshold_rad,
        intent=params.intent,
        emg=_emg_spec(params),
        law=law,
    )
    setup, centres = active.controller_setup(
        model, flexion, extension, nodes=controller.nodes, seed=controller.seed
    )
    limits = SafetyLimits(flexion_limit_rad=flexion, extension_limit_rad=extension)
    return LoopSpec(
        load_driver_config(station.driver),
        controller.name,
        setup,
        centres,
        limits,
        0.01,
        duration_s=None,
        active=active,
    )

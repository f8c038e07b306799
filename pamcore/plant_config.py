"""The plant's configuration, read from TOML (``docs/plant.md`` documents every field).

A plant file has three parts::

    [rig]              # the whole rig: integration and timing
    [finger_defaults]  # every per-finger field, for all five fingers
    [finger.thumb]     # optional per-finger overrides of any finger field

Every field is required in ``[finger_defaults]`` and ``[rig]``: a file never
silently falls back to a number it does not state. Errors name the field and
its allowed range in one line (:class:`~pamcore.exceptions.ParameterError`).
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from pamcore.exceptions import ParameterError
from pamcore.parameters import FINGERS
from pamcore.tomlfile import read_toml

_M = TypeVar("_M", bound=BaseModel)

_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class RigConfig(BaseModel):
    """Whole-rig settings."""

    model_config = _STRICT

    substeps: Annotated[int, Field(ge=1, le=100)]
    """RK4 sub-steps per control period."""
    timing_jitter_s: Annotated[float, Field(ge=0.0, le=0.01)]
    """Standard deviation of the sampling interval of the rig's loop, s."""


class FingerPlantConfig(BaseModel):
    """One finger's PAM, pressure path, sensors and patient load."""

    model_config = _STRICT

    # Table 1 geometry and the material.
    length_m: Annotated[float, Field(gt=0.02, le=0.3)]
    radius_m: Annotated[float, Field(gt=0.001, le=0.03)]
    cavity_a_radius_m: Annotated[float, Field(gt=0.0, le=0.02)]
    cavity_b_radius_m: Annotated[float, Field(gt=0.0, le=0.02)]
    cavity_a_eccentricity_m: Annotated[float, Field(gt=0.0, le=0.02)]
    cavity_b_eccentricity_m: Annotated[float, Field(gt=0.0, le=0.02)]
    windings: Annotated[int, Field(ge=0, le=1000)]
    winding_pitch_m: Annotated[float, Field(gt=0.0, le=0.05)]
    mass_kg: Annotated[float, Field(gt=0.0, le=1.0)]
    shear_modulus_pa: Annotated[float, Field(ge=1e3, le=1e8)]
    # Calibrated factors of the Lagrangian model (pamcore.model).
    pressure_gain: Annotated[float, Field(gt=0.0, le=1000.0)]
    stiffness_scale: Annotated[float, Field(gt=0.0, le=1000.0)]
    extension_gain: Annotated[float, Field(gt=0.0, le=1000.0)]
    damping_n_m_s_rad: Annotated[float, Field(ge=0.0, le=10.0)]
    # Pressure path.
    valve_time_constant_s: Annotated[float, Field(gt=0.0, le=5.0)]
    valve_deadband_kpa: Annotated[float, Field(ge=0.0, le=50.0)]
    fill_time_constant_s: Annotated[float, Field(gt=0.0, le=10.0)]
    vent_time_constant_s: Annotated[float, Field(gt=0.0, le=10.0)]
    max_fill_rate_kpa_s: Annotated[float, Field(gt=0.0, le=1e5)]
    max_vent_rate_kpa_s: Annotated[float, Field(gt=0.0, le=1e5)]
    pressure_ripple_kpa: Annotated[float, Field(ge=0.0, le=50.0)]
    pressure_ripple_time_constant_s: Annotated[float, Field(gt=0.0, le=10.0)]
    # Hysteresis (Bouc-Wen).
    hysteresis_torque_n_m: Annotated[float, Field(ge=0.0, le=1.0)]
    hysteresis_width_rad: Annotated[float, Field(gt=0.0, le=1.0)]
    # Sensors.
    sensor_noise_rad: Annotated[float, Field(ge=0.0, le=0.5)]
    sensor_resolution_rad: Annotated[float, Field(gt=0.0, le=0.1)]
    pressure_resolution_kpa: Annotated[float, Field(gt=0.0, le=10.0)]
    # The patient's finger.
    finger_flexion_stiffness_n_m_rad: Annotated[float, Field(ge=0.0, le=10.0)]
    finger_extension_stiffness_n_m_rad: Annotated[float, Field(ge=0.0, le=10.0)]
    finger_damping_n_m_s_rad: Annotated[float, Field(ge=0.0, le=10.0)]
    finger_inertia_kg_m2: Annotated[float, Field(ge=0.0, le=0.01)]
    spastic_gain_n_m_s_rad: Annotated[float, Field(ge=0.0, le=1.0)]
    spastic_threshold_rad_s: Annotated[float, Field(ge=0.0, le=100.0)]

    @model_validator(mode="after")
    def _cavities_inside_body(self) -> FingerPlantConfig:
        for side in ("a", "b"):
            r = getattr(self, f"cavity_{side}_radius_m")
            e = getattr(self, f"cavity_{side}_eccentricity_m")
            if r + e >= self.radius_m:
                raise ValueError(
                    f"cavity_{side}_radius_m + cavity_{side}_eccentricity_m must be below "
                    f"radius_m ({self.radius_m:g} m), got {r + e:g} m"
                )
        if self.cavity_a_eccentricity_m < self.cavity_a_radius_m:
            raise ValueError("cavity_a_eccentricity_m must be at least cavity_a_radius_m")
        if self.cavity_b_eccentricity_m < self.cavity_b_radius_m:
            raise ValueError("cavity_b_eccentricity_m must be at least cavity_b_radius_m")
        return self


FINGER_FIELDS: tuple[str, ...] = tuple(FingerPlantConfig.model_fields)


@dataclass(frozen=True)
class PlantConfig:
    """A whole plant: the rig and five fingers, in :data:`~pamcore.parameters.FINGERS` order."""

    rig: RigConfig
    fingers: tuple[FingerPlantConfig, ...]
    source: str = "<memory>"

    def column(self, field: str) -> np.ndarray[Any, np.dtype[np.float64]]:
        """One finger field as a ``(5,)`` array."""
        return np.array([float(getattr(f, field)) for f in self.fingers])

    def with_fingers(self, **changes: Any) -> PlantConfig:
        """A copy with the same change applied to every finger (validated)."""
        fingers = tuple(
            _validated(FingerPlantConfig, {**f.model_dump(), **changes}, "finger")
            for f in self.fingers
        )
        return PlantConfig(self.rig, fingers, self.source)

    @staticmethod
    def from_mapping(data: Mapping[str, Any], source: str = "<memory>") -> PlantConfig:
        """Validate a parsed plant file."""
        unknown = set(data) - {"rig", "finger_defaults", "finger"}
        if unknown:
            raise ParameterError(
                sorted(unknown)[0], "unknown section; allowed: rig, finger_defaults, finger"
            )
        for section in ("rig", "finger_defaults"):
            if section not in data:
                raise ParameterError(section, "missing section")
        rig = _validated(RigConfig, data["rig"], "rig")
        overrides = data.get("finger", {})
        if not isinstance(overrides, Mapping):
            raise ParameterError("finger", "must be a table of per-finger tables")
        for name in overrides:
            if name not in FINGERS:
                raise ParameterError(
                    f"finger.{name}", f"unknown finger; allowed: {', '.join(FINGERS)}"
                )
        defaults = dict(data["finger_defaults"])
        _validated(FingerPlantConfig, defaults, "finger_defaults")
        fingers = tuple(
            _validated(
                FingerPlantConfig,
                {**defaults, **overrides.get(name, {})},
                f"finger.{name}" if name in overrides else "finger_defaults",
            )
            for name in FINGERS
        )
        return PlantConfig(rig, fingers, source)

    @staticmethod
    def load(path: str | Path) -> PlantConfig:
        """Read and validate a plant TOML file."""
        return PlantConfig.from_mapping(read_toml(path, "plant"), str(path))

    @staticmethod
    def paper_twin() -> PlantConfig:
        """The calibrated digital twin of the paper's rig (``examples/plants/paper-twin.toml``)."""
        ref = resources.files("pamcore").joinpath("data/paper-twin.toml")
        data = tomllib.loads(ref.read_text(encoding="utf-8"))
        return PlantConfig.from_mapping(data, "paper-twin")


def _validated(model: type[_M], data: Any, where: str) -> _M:
    if not isinstance(data, Mapping):
        raise ParameterError(where, "must be a table")
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"])
        field = f"{where}.{loc}" if loc else where
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = f"unknown field; allowed: {', '.join(model.model_fields)}"
        elif err["type"] == "missing":
            msg = "missing field"
        raise ParameterError(field, msg) from None

"""Request and response models of ``/stations``."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

from hardware.config import load_driver_config
from hardware.errors import DriverConfigError

_IN = ConfigDict(extra="forbid")
Driver = Annotated[
    dict[str, Any],
    Field(
        examples=[{"type": "simulated", "seed": 0}],
        description="a driver configuration (docs/architecture.md): simulated, serial or nidaq",
    ),
]


def _valid_driver(value: dict[str, Any]) -> dict[str, Any]:
    try:
        return load_driver_config(value).model_dump(mode="json")
    except DriverConfigError as exc:
        raise ValueError(str(exc)) from None


class StationCreate(BaseModel):
    model_config = _IN

    name: Annotated[str, Field(min_length=1, max_length=64, examples=["Room 2, bed A"])]
    location: Annotated[str, Field(max_length=128)] = ""
    driver: Driver = Field(default_factory=lambda: {"type": "simulated"})

    _driver = field_validator("driver")(_valid_driver)


class StationUpdate(BaseModel):
    model_config = _IN

    name: Annotated[str, Field(min_length=1, max_length=64)] | None = None
    location: Annotated[str, Field(max_length=128)] | None = None
    driver: Driver | None = None
    active: bool | None = None

    @field_validator("driver")
    @classmethod
    def _driver(cls, value: dict[str, Any] | None) -> dict[str, Any] | None:
        return None if value is None else _valid_driver(value)


BUSY = "busy"


class StationOut(BaseModel):
    id: int
    name: str
    location: str
    driver_type: str
    active: bool
    run_id: int | None = Field(
        description="the session running on it, if any (and if it is one of your patients')"
    )
    run_status: str | None = Field(
        description=f"its status; {BUSY!r} for another therapist's patient's session"
    )
    viewers: int
    hand_view_path: str = Field(description="the 3D hand, to embed in an iframe")

"""What the takes and sources API takes and gives."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import AliasChoices, AliasPath, BaseModel, ConfigDict, Field

from hardware.takes import MARKER_NOISE_WARN_MM

_IN = ConfigDict(extra="forbid", allow_inf_nan=False)


class TakeOut(BaseModel):
    # Read from a TakeRecord (from_attributes): the noise estimates from its ``noise``.
    model_config = ConfigDict(from_attributes=True)

    id: int
    patient_id: int
    name: str
    source: str
    rate_hz: float
    frames: int
    duration_s: float
    bad: list[str] = Field(description="what is wrong in the data, one sentence each")
    notes: list[str] = Field(description="what the import did (gaps filled, units)")
    marker_noise_mm: dict[str, float] = Field(
        default_factory=dict,
        validation_alias=AliasChoices("marker_noise_mm", AliasPath("noise", "marker_mm")),
        description="per marker, its estimated noise (RMS per axis, mm); above "
        f"{MARKER_NOISE_WARN_MM:g} mm the take is flagged in `bad`. Empty for angle takes",
    )
    angle_noise_rad: dict[str, float] = Field(
        default_factory=dict,
        validation_alias=AliasChoices("angle_noise_rad", AliasPath("noise", "angle_rad")),
        description="per finger, the noise the markers put into its bending angle (RMS, rad)",
    )
    created_at: datetime


class MarkerSetOut(BaseModel):
    """A marker set a take may be uploaded with (``marker_set`` of the upload)."""

    name: str
    shipped: bool = Field(description="comes with pamdash (else uploaded by an admin)")
    markers: list[str] = Field(description="the 16 names: wrist, then MCP, PIP, DIP per finger")


class TakePreview(TakeOut):
    """The take's angles, rad, thinned to at most ``points`` frames for a chart."""

    t_s: list[float]
    angles_rad: list[list[float | None]]


class TakeRecording(BaseModel):
    """Record a live source into a take (the request returns when it is done)."""

    model_config = _IN

    name: Annotated[str, Field(min_length=1, max_length=128)]
    lsl_name: Annotated[str | None, Field(max_length=128)] = None
    lsl_type: Annotated[str | None, Field(max_length=64)] = None
    duration_s: Annotated[float, Field(gt=0.5, le=120.0)] = 10.0


class LslStreamOut(BaseModel):
    name: str
    type: str
    channels: int
    rate_hz: float
    usable: bool = Field(description="5 (angles) or 48 (markers) channels")


class SourcesOut(BaseModel):
    """Where a mirror session's healthy hand can come from, now."""

    lsl_streams: list[LslStreamOut]
    glove_stations: list[int] = Field(
        description="idle stations whose glove can be worn on the healthy hand (sensors only)"
    )
    takes: Literal["per patient: GET /patients/{id}/takes"] = (
        "per patient: GET /patients/{id}/takes"
    )

"""What the patients API takes and gives."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import AwareDatetime, BaseModel, BeforeValidator, ConfigDict, Field

from backend.sessions.schemas import ModeParameters
from hardware.calibration import FlexCalibration, RangeOfMotion

_IN = ConfigDict(extra="forbid", allow_inf_nan=False)
_ROW = ConfigDict(from_attributes=True)
"""A response that shows a row: ``Model.model_validate(orm_object)``."""

Code = Annotated[
    str,
    Field(
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_-]{2,31}$",
        examples=["P-0042"],
        description="pseudonymous code: 3-32 letters, digits, - or _; never a name",
    ),
]
FingerLengths = Annotated[
    list[Annotated[float, Field(ge=20.0, le=150.0)]],
    Field(
        min_length=5,
        max_length=5,
        examples=[[60.0, 75.0, 80.0, 75.0, 60.0]],
        description="thumb, index, middle, ring, little; mm",
    ),
]
Side = Literal["left", "right"]


class PatientCreate(BaseModel):
    model_config = _IN

    code: Code
    affected_side: Side
    finger_lengths_mm: FingerLengths
    notes: Annotated[str, Field(max_length=2000)] = ""
    therapist_ids: list[int] | None = Field(
        default=None, description="who may see the patient; by default the creator (a therapist)"
    )


class PatientUpdate(BaseModel):
    model_config = _IN

    code: Code | None = None
    affected_side: Side | None = None
    finger_lengths_mm: FingerLengths | None = None
    notes: Annotated[str, Field(max_length=2000)] | None = None


class TherapistAssignment(BaseModel):
    model_config = _IN

    therapist_ids: list[int]


RECORD_TEXT_PATTERN = r"^\S(.*\S)?$"
"""The shape of every short text a record keeps (a range of motion's method among them):
not empty, no line breaks, no leading or trailing space. Each such text is a valid FHIR
``string`` (``tests/test_hardening.py`` checks it against the FHIR model): an empty one
made the patient's FHIR export fail for good."""


RomMethod = Literal[
    "goniometer, active", "goniometer, passive", "glove, active", "glove, passive", "manual"
]
"""How a range of motion was measured: the instrument and whether the patient moved the
finger (active) or the therapist did (passive). "manual" is what records from before the
method was asked say."""


class RangeOfMotionIn(RangeOfMotion):
    source: RomMethod = Field(
        default="manual", description="the method: instrument, active or passive"
    )
    measured_at: AwareDatetime | None = Field(
        default=None,
        description="when it was measured (not in the future, nor before the newest stored "
        "measurement: sessions are limited to the newest); now when left out",
    )


def _full_name(person: object) -> object:
    """A person (a :class:`~backend.storage.models.User`) by their full name."""
    return getattr(person, "full_name", person)


class _RangeRecordOut(BaseModel):
    model_config = _ROW

    id: int
    measured_at: datetime
    source: str
    confirmed_at: datetime | None = Field(
        description="when a therapist confirmed it (entered by hand: when entered); sessions "
        "are limited to the newest confirmed measurement; null until then"
    )
    confirmed_by: Annotated[str | None, BeforeValidator(_full_name)] = Field(
        description="the full name of who confirmed it"
    )
    run_id: int | None = Field(description="the assessment session that measured it")


class RangeOfMotionOut(_RangeRecordOut):
    """A range of motion with every finger's value: one entered, or a confirmed one."""

    flexion_rad: list[float]
    extension_rad: list[float]


class MeasuredRangeOut(_RangeRecordOut):
    """Any stored range of motion, confirmed or not."""

    flexion_rad: list[float | None] = Field(
        description="per finger, rad; null where a glove assessment could not measure it"
    )
    extension_rad: list[float | None]


class ResistanceOut(BaseModel):
    """A finger's resistance index from a glove assessment (``docs/assessments.md``): NOT a
    Modified Ashworth score."""

    model_config = _ROW

    id: int
    run_id: int | None
    finger: str
    measured_at: datetime
    method: str
    stiffness_n_m_rad: float = Field(description="static part: the finger's stiffness")
    velocity_n_m_s_rad: float = Field(
        description="velocity-dependent part: resistance growing with the stretch's speed "
        "(a spasticity indicator)"
    )
    slow_kpa: float = Field(description="extra chamber-A pressure the slow stretch took, kPa")
    fast_kpa: float = Field(description="extra chamber-A pressure the fast stretch took, kPa")
    slow_rad_s: float = Field(description="the slow stretch's speed as measured, rad/s")
    fast_rad_s: float = Field(description="the fast stretch's speed as measured, rad/s")


class CalibrationOut(BaseModel):
    model_config = _ROW

    id: int
    recorded_at: datetime
    calibration: FlexCalibration


class PlanCreate(BaseModel):
    """A therapy plan: what is prescribed, how often."""

    model_config = _IN

    title: Annotated[str, Field(min_length=1, max_length=128, examples=["Passive, 4 weeks"])]
    parameters: ModeParameters
    sessions_per_week: Annotated[int, Field(ge=1, le=21, examples=[5])]


class PlanUpdate(BaseModel):
    """A plan's changes; what is left out stays as it was. Bookings already made from the
    plan keep their own parameters."""

    model_config = _IN

    title: Annotated[str, Field(min_length=1, max_length=128)] | None = None
    parameters: ModeParameters | None = None
    sessions_per_week: Annotated[int, Field(ge=1, le=21)] | None = None


class PlanOut(BaseModel):
    model_config = _ROW

    id: int
    patient_id: int
    title: str
    mode: str
    parameters: dict[str, object]
    sessions_per_week: int
    created_at: datetime


class PatientOut(BaseModel):
    id: int
    code: str
    affected_side: Side
    finger_lengths_mm: list[float]
    notes: str
    therapist_ids: list[int]
    range_of_motion: RangeOfMotionOut | None
    """The newest measurement; the session limits come from it."""
    flexion_limit_rad: list[float] = Field(
        description="what each finger's peak is limited to now, rad (thumb to little): the "
        "newest measured flexion, else the paper's Table 2 until one is measured"
    )
    calibration: CalibrationOut | None
    created_at: datetime

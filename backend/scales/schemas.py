"""What the clinical-scales API takes and gives: a body per scale (each has its own
route); a stored entry comes back with its ``scale``. A score the scale cannot give is
refused naming the field and the values it can take (``docs/api.md``); every item of a
Fugl-Meyer part must be there, and no other."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    AfterValidator,
    AwareDatetime,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    model_validator,
)
from pydantic_core import PydanticCustomError

from backend.patients.schemas import RECORD_TEXT_PATTERN
from backend.scales.definitions import (
    ARAT_MAX,
    BOX_AND_BLOCK_MAX,
    FUGL_MEYER_HAND,
    FUGL_MEYER_WRIST,
    MAS_FINGERS,
    MAS_MEANING,
    FuglMeyerItem,
    MasGrade,
)

_IN = ConfigDict(extra="forbid", allow_inf_nan=False)


def _whole(value: Any) -> Any:
    """A score is a JSON integer: not ``true``, not ``"2"``, not ``2.0``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise PydanticCustomError("int_type", "must be a whole number (a JSON integer)")
    return value


def _bounded(low: int, high: int, unit: str) -> AfterValidator:
    def check(value: int) -> int:
        if not low <= value <= high:
            raise PydanticCustomError(
                "out_of_range",
                "must be a whole number from {low} to {high} {unit}; not {value}",
                {"low": low, "high": high, "unit": unit, "value": value},
            )
        return value

    return AfterValidator(check)


def _range(low: int, high: int) -> dict[str, Any]:
    return {"minimum": low, "maximum": high}


AratTotal = Annotated[
    int,
    BeforeValidator(_whole),
    _bounded(0, ARAT_MAX, "points"),
    Field(
        description=f"the sum of the 19 items, each 0-3: 0 to {ARAT_MAX}",
        json_schema_extra=_range(0, ARAT_MAX),
    ),
]
Blocks = Annotated[
    int,
    BeforeValidator(_whole),
    _bounded(0, BOX_AND_BLOCK_MAX, "blocks"),
    Field(json_schema_extra=_range(0, BOX_AND_BLOCK_MAX)),
]


FuglMeyerScore = Annotated[Literal[0, 1, 2], BeforeValidator(_whole)]
"""0 cannot, 1 partly, 2 fully (Gladstone et al. 2002)."""


def _item_doc(item: FuglMeyerItem) -> str:
    zero, one, two = item.scores
    return f"{item.label}: {item.task}. 0 {zero}; 1 {one}; 2 {two}"


class _Part(BaseModel):
    """A Fugl-Meyer part: every one of its items, each 0, 1 or 2."""

    model_config = _IN
    PART: ClassVar[str]
    ITEMS: ClassVar[tuple[FuglMeyerItem, ...]]

    @model_validator(mode="before")
    @classmethod
    def _all_items(cls, data: Any) -> Any:
        # One sentence for a wrong set of items, naming the part's items, rather than a
        # "missing" per absent item and an "extra" per unknown one.
        if not isinstance(data, dict):
            return data
        allowed = [i.key for i in cls.ITEMS]
        unknown = [k for k in data if k not in allowed]
        missing = [k for k in allowed if k not in data]
        if unknown or missing:
            said = [f"unknown item {k!r}" for k in unknown] + [f"{k!r} missing" for k in missing]
            raise PydanticCustomError(
                "fugl_meyer_items",
                "the {part} part has {count} items, each 0, 1 or 2: {items}; {problems}",
                {
                    "part": cls.PART,
                    "count": len(allowed),
                    "items": ", ".join(allowed),
                    "problems": ", ".join(said),
                },
            )
        return data


def _fm(item: FuglMeyerItem) -> Any:
    return Field(description=_item_doc(item))


_WRIST = {i.key: i for i in FUGL_MEYER_WRIST}
_HAND = {i.key: i for i in FUGL_MEYER_HAND}


class FuglMeyerWrist(_Part):
    """Part C of the upper-extremity assessment (Fugl-Meyer et al. 1975), paraphrased."""

    PART = "wrist"
    ITEMS = FUGL_MEYER_WRIST
    stability_elbow_90: FuglMeyerScore = _fm(_WRIST["stability_elbow_90"])
    flexion_extension_elbow_90: FuglMeyerScore = _fm(_WRIST["flexion_extension_elbow_90"])
    stability_elbow_0: FuglMeyerScore = _fm(_WRIST["stability_elbow_0"])
    flexion_extension_elbow_0: FuglMeyerScore = _fm(_WRIST["flexion_extension_elbow_0"])
    circumduction: FuglMeyerScore = _fm(_WRIST["circumduction"])


class FuglMeyerHand(_Part):
    """Part D of the upper-extremity assessment (Fugl-Meyer et al. 1975), paraphrased."""

    PART = "hand"
    ITEMS = FUGL_MEYER_HAND
    mass_flexion: FuglMeyerScore = _fm(_HAND["mass_flexion"])
    mass_extension: FuglMeyerScore = _fm(_HAND["mass_extension"])
    hook_grasp: FuglMeyerScore = _fm(_HAND["hook_grasp"])
    thumb_adduction: FuglMeyerScore = _fm(_HAND["thumb_adduction"])
    pincer_grasp: FuglMeyerScore = _fm(_HAND["pincer_grasp"])
    cylinder_grasp: FuglMeyerScore = _fm(_HAND["cylinder_grasp"])
    spherical_grasp: FuglMeyerScore = _fm(_HAND["spherical_grasp"])


assert list(FuglMeyerWrist.model_fields) == list(_WRIST)
assert list(FuglMeyerHand.model_fields) == list(_HAND)


MasFinger = Annotated[
    MasGrade | None,
    Field(description="; ".join(f"{g} {m}" for g, m in MAS_MEANING.items()) + "; null: not tested"),
]


class AshworthFingers(BaseModel):
    """The grade of each finger's flexors, thumb to little; null for a finger not tested."""

    model_config = _IN

    thumb: MasFinger
    index: MasFinger
    middle: MasFinger
    ring: MasFinger
    little: MasFinger

    @model_validator(mode="after")
    def _one_tested(self) -> AshworthFingers:
        if all(getattr(self, f) is None for f in MAS_FINGERS):
            raise PydanticCustomError(
                "no_finger_graded", "grade at least one finger (0, 1, 1+, 2, 3 or 4)"
            )
        return self


assert tuple(AshworthFingers.model_fields) == MAS_FINGERS


# -- the scores of each scale, as stored -----------------------------------------------------


class FuglMeyerScores(BaseModel):
    model_config = _IN

    wrist: FuglMeyerWrist
    hand: FuglMeyerHand


class AratScores(BaseModel):
    model_config = _IN

    total: AratTotal


class BoxAndBlockScores(BaseModel):
    model_config = _IN

    affected_blocks: Blocks = Field(description="blocks the affected hand moved in 60 s")
    unaffected_blocks: Blocks = Field(description="blocks the other hand moved in 60 s")


class AshworthScores(BaseModel):
    model_config = _IN

    fingers: AshworthFingers


# -- requests --------------------------------------------------------------------------------


class _Entered(BaseModel):
    """What every entry has beside its scores."""

    model_config = _IN

    assessed_at: AwareDatetime | None = Field(
        default=None,
        description="when the patient was assessed (not in the future); now if left out",
    )
    notes: Annotated[str, Field(max_length=500, pattern=RECORD_TEXT_PATTERN)] | None = Field(
        default=None, description="one line: the conditions, anything unusual"
    )


class FuglMeyerIn(FuglMeyerScores, _Entered):
    """The wrist and hand parts of the Fugl-Meyer upper-extremity assessment."""


class AratIn(AratScores, _Entered):
    """The Action Research Arm Test's total."""


class BoxAndBlockIn(BoxAndBlockScores, _Entered):
    """Blocks moved in 60 s by each hand."""


class AshworthIn(AshworthScores, _Entered):
    """The Modified Ashworth grade of each finger's flexors."""


# -- responses -------------------------------------------------------------------------------


class _Record(BaseModel):
    id: int
    patient_id: int
    assessed_at: datetime
    notes: str | None
    entered_by: str | None = Field(description="the account that entered it (null: deleted since)")
    entered_at: datetime


class FuglMeyerOut(FuglMeyerScores, _Record):
    scale: Literal["fugl-meyer"]
    wrist_total: int = Field(description="0 to 10")
    hand_total: int = Field(description="0 to 14")
    total: int = Field(description="wrist and hand, 0 to 24")


class AratOut(AratScores, _Record):
    scale: Literal["arat"]


class BoxAndBlockOut(BoxAndBlockScores, _Record):
    scale: Literal["box-and-block"]


class AshworthOut(AshworthScores, _Record):
    scale: Literal["modified-ashworth"]


ScaleOut = Annotated[
    FuglMeyerOut | AratOut | BoxAndBlockOut | AshworthOut, Field(discriminator="scale")
]

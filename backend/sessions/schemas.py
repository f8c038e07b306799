"""Session modes, their parameters, and what the sessions API gives back."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal, cast

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from hardware.assessment import TESTS as ASSESSMENT_TESTS
from pamcore.controllers import CONTROLLERS, DEFAULT_CONTROLLER
from pamcore.identification import IDENTIFICATION_MAX_A_KPA, IDENTIFICATION_MAX_B_KPA
from pamcore.parameters import CHAMBER_A_MAX_KPA, CHAMBER_B_MAX_KPA, FINGERS

_IN = ConfigDict(extra="forbid", allow_inf_nan=False)

Finger = Literal["thumb", "index", "middle", "ring", "little"]
ControllerName = Literal["pamdash", "rbfnno", "rbfnn", "pid", "fuzzy-pid", "bpnn", "rbfnno-ff"]
assert set(ControllerName.__args__) == set(CONTROLLERS)  # type: ignore[attr-defined]
assert Finger.__args__ == FINGERS  # type: ignore[attr-defined]

RunStatus = Literal["running", "paused", "completed", "aborted", "faulted", "not_started"]
"""``not_started``: the glove or the mirror source could not be started; kept (with the
reason in ``end_reason``) for the audit, but not a session: reports, adherence, minutes
and FHIR leave it out."""


HandModelChoice = Literal["identify", "previous", "nominal"]


class HandFingerOut(BaseModel):
    """One finger of an identified hand (``docs/control.md``)."""

    flexion_stiffness_n_m_rad: float | None
    hysteresis_n_m: float | None
    determined: bool
    residual_rad: float | None = Field(description="the fit's RMS residual, as an angle")
    moved_rad: float | None = Field(description="how far the finger moved in the protocol")
    note: str = Field(description="why the finger is not determined; empty if it is")


class HandModelOut(BaseModel):
    """The hand the controller started from: identified at this session's start
    (``identified``) or reused from an earlier one (``session N``)."""

    source: str
    fingers: dict[Finger, HandFingerOut]


class ControllerSettings(BaseModel):
    """The controller and its settings: pamdash's own by default (``docs/control.md``); the
    paper's RBFNNO and the others are research controllers. ``nodes`` is for RBF networks."""

    model_config = _IN

    name: ControllerName = cast(ControllerName, DEFAULT_CONTROLLER)
    nodes: Annotated[int, Field(ge=2, le=50, description="RBF hidden nodes")] = 10
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 0
    hand_model: HandModelChoice | None = Field(
        default=None,
        description="identify: 13 s of small chamber-A steps before tracking fit each "
        "finger's stiffness and hysteresis (docs/control.md); previous: start from the "
        "patient's last identified hand; nominal: Table 2's. Default: identify for "
        "controllers with a hand model (pamdash), nominal for the others.",
    )


PeakRad = Annotated[
    float,
    Field(gt=0.0, le=2.5, examples=[1.2], description="peak flexion; at most the patient's range"),
]


class PassiveParameters(BaseModel):
    """Repetitive flexion and extension along a minimum-jerk trajectory."""

    model_config = _IN

    mode: Literal["passive"] = "passive"
    peak_rad: Annotated[
        PeakRad, Field(description="peak flexion of every finger moved without its own peak")
    ]
    finger_peaks_rad: dict[Finger, PeakRad] | None = Field(
        default=None,
        examples=[{"thumb": 0.8, "ring": 1.0}],
        description="a peak of its own per finger, rad, each within that finger's range; "
        "each finger named must be one of `fingers`",
    )
    period_s: Annotated[
        float,
        Field(ge=4.0, le=120.0, examples=[25.0], description="one flexion-extension cycle, s"),
    ]
    repetitions: Annotated[int, Field(ge=1, le=500, examples=[10])]
    fingers: Annotated[list[Finger], Field(min_length=1, max_length=5)] = Field(
        default_factory=lambda: cast("list[Finger]", list(FINGERS))
    )
    hold_peak_s: Annotated[float, Field(ge=0.0, le=30.0)] = 0.0
    hold_rest_s: Annotated[float, Field(ge=0.0, le=30.0)] = 0.0

    @model_validator(mode="after")
    def _peaks_of_moved_fingers(self) -> PassiveParameters:
        for name in self.finger_peaks_rad or {}:
            if name not in self.fingers:
                raise ValueError(
                    f"finger_peaks_rad gives the {name} a peak, but the {name} is not "
                    "among the fingers moved"
                )
        return self

    def peak_of(self, finger: Finger) -> float:
        """The finger's peak flexion, rad: its own, else ``peak_rad`` (0 if not moved)."""
        if finger not in self.fingers:
            return 0.0
        return (self.finger_peaks_rad or {}).get(finger, self.peak_rad)


class TakeSource(BaseModel):
    """A recorded take of the patient's healthy hand, played back."""

    model_config = _IN

    kind: Literal["take"] = "take"
    take_id: int


class LslSource(BaseModel):
    """A live Lab Streaming Layer stream (5 angles, rad, or 48 marker coordinates)."""

    model_config = _IN

    kind: Literal["lsl"] = "lsl"
    name: Annotated[str | None, Field(max_length=128, examples=["HealthyHand"])] = None
    stream_type: Annotated[str | None, Field(max_length=64, examples=["FingerAngles"])] = None


class GloveSource(BaseModel):
    """A second glove, of another station, worn on the healthy hand: sensors only."""

    model_config = _IN

    kind: Literal["glove"] = "glove"
    station_id: int


MirrorSourceIn = Annotated[TakeSource | LslSource | GloveSource, Field(discriminator="kind")]
FiveAngles = Annotated[
    list[Annotated[float, Field(ge=0.0, le=3.5)]], Field(min_length=5, max_length=5)
]


class MirrorParameters(BaseModel):
    """The healthy hand drives the affected one, finger by finger (``docs/mirror.md``)."""

    model_config = _IN

    mode: Literal["mirror"] = "mirror"
    source: MirrorSourceIn
    duration_s: Annotated[
        float, Field(gt=0.0, le=3600.0, description="live sources: how long; a take plays once")
    ] = 300.0
    healthy_flexion_rad: FiveAngles | None = Field(
        default=None,
        description="the healthy hand's full flexion per finger, for live sources (default "
        "2.5 rad: a fist, by the marker angle); a take's own range is used for a take",
    )
    healthy_extension_rad: FiveAngles | None = None
    cutoff_hz: Annotated[
        float, Field(ge=0.5, le=10.0, description="smoothing; its delay is 1/(2π·cutoff)")
    ] = 4.0


class IdentificationParameters(BaseModel):
    """The identification protocol (``docs/plant.md``, "Fitting the twin to a real glove"):
    open-loop pressure steps and sweeps per chamber, through the safety supervisor, within
    the patient's range; about 4.5 minutes. Its samples CSV is what ``pamdash twin fit``
    reads."""

    model_config = _IN

    mode: Literal["identification"] = "identification"
    max_a_kpa: Annotated[
        float,
        Field(
            ge=10.0,
            le=CHAMBER_A_MAX_KPA,
            description="chamber A's top, kPa; the "
            "supervisor's range hold stops a finger at the patient's flexion before it",
        ),
    ] = IDENTIFICATION_MAX_A_KPA
    max_b_kpa: Annotated[
        float, Field(ge=10.0, le=CHAMBER_B_MAX_KPA, description="chamber B's top, kPa")
    ] = IDENTIFICATION_MAX_B_KPA
    seed: Annotated[int, Field(ge=0, le=2**31 - 1, description="the validation part's levels")] = 0


AssessmentTest = Literal["active_range", "passive_range", "resistance"]


class AssessmentParameters(BaseModel):
    """Glove assessments (``docs/assessments.md``): the active and passive range of motion
    of all five fingers, and the resistance index of the fingers asked for; at most about
    a minute. The passive test and the resistance index need each finger's confirmed range
    of motion; the active test needs none."""

    model_config = _IN

    mode: Literal["assessment"] = "assessment"
    tests: Annotated[list[AssessmentTest], Field(min_length=1, max_length=3)] = Field(
        default_factory=lambda: cast("list[AssessmentTest]", list(ASSESSMENT_TESTS))
    )
    fingers: Annotated[
        list[Finger],
        Field(min_length=1, max_length=5, description="the resistance index's fingers"),
    ] = Field(default_factory=lambda: cast("list[Finger]", list(FINGERS)))
    passive_max_a_kpa: Annotated[
        float, Field(ge=20.0, le=CHAMBER_A_MAX_KPA, description="the passive flexion's top, kPa")
    ] = 150.0
    passive_max_b_kpa: Annotated[
        float, Field(ge=10.0, le=CHAMBER_B_MAX_KPA, description="the passive extension's top, kPa")
    ] = 50.0

    @field_validator("tests", "fingers")
    @classmethod
    def _once_each(cls, values: list[str]) -> list[str]:
        twice = sorted({v for v in values if values.count(v) > 1})
        if twice:
            raise ValueError(f"{', '.join(twice)} given more than once")
        return values


class EmgStream(BaseModel):
    """A surface-EMG stream over Lab Streaming Layer and the intention read from it
    (``docs/active.md``: every parameter's default and source)."""

    model_config = _IN

    name: Annotated[str | None, Field(max_length=128, examples=["FlexorEMG"])] = None
    stream_type: Annotated[str | None, Field(max_length=64)] = "EMG"
    channels: Annotated[int, Field(ge=1, le=16, description="electrode pairs the stream has")] = 1
    baseline_s: Annotated[float, Field(ge=0.5, le=30.0, description="rest recorded first, s")] = 3.0
    onset_ratio: Annotated[float, Field(ge=1.2, le=50.0, description="onset, rest baselines")] = 3.0
    offset_ratio: Annotated[float, Field(ge=1.0, le=50.0, description="offset, baselines")] = 2.0
    refractory_s: Annotated[float, Field(ge=0.0, le=10.0)] = 0.5
    switch_hold_s: Annotated[
        float,
        Field(ge=0.3, le=10.0, description="a contraction this long releases the grasp, s"),
    ] = 1.5


class AssistanceSettings(BaseModel):
    """The assist-as-needed law (``docs/active.md``)."""

    model_config = _IN

    forgetting: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.9
    error_gain: Annotated[float, Field(ge=0.0, lt=2.0, description="below 1 + forgetting")] = 1.5
    tolerance: Annotated[float, Field(ge=0.0, le=0.5, description="success band, of the move")] = (
        0.1
    )
    initial: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0


class ActiveParameters(BaseModel):
    """Assist-as-needed: the patient starts each movement, the glove adds what they lack
    (``docs/active.md``)."""

    model_config = _IN

    mode: Literal["active"] = "active"
    target_rad: Annotated[
        float,
        Field(gt=0.0, le=2.5, examples=[1.0], description="flexion to reach; within the range"),
    ]
    repetitions: Annotated[int, Field(ge=1, le=500, examples=[10])]
    fingers: Annotated[list[Finger], Field(min_length=1, max_length=5)] = Field(
        default_factory=lambda: cast("list[Finger]", list(FINGERS))
    )
    intent: Literal["flex", "emg"] = Field(
        default="flex",
        description="how the patient starts a movement: moving the finger, or EMG over LSL",
    )
    movement_s: Annotated[
        float,
        Field(
            ge=2.0,
            le=10.0,
            description="time to reach the target, s (at least 2: a passive cycle's ramps)",
        ),
    ] = 3.0
    hold_s: Annotated[float, Field(ge=0.0, le=60.0, description="grasp held, s (EMG: at most)")] = (
        2.0
    )
    start_after_s: Annotated[
        float, Field(ge=2.0, le=120.0, description="no intention this long: the glove starts")
    ] = 10.0
    flex_threshold_rad: Annotated[
        float, Field(ge=0.02, le=0.5, description="flex intention: movement towards the target")
    ] = 0.08
    emg: EmgStream | None = None
    assistance: AssistanceSettings = Field(default_factory=AssistanceSettings)


ModeParameters = Annotated[
    PassiveParameters
    | MirrorParameters
    | IdentificationParameters
    | AssessmentParameters
    | ActiveParameters,
    Field(discriminator="mode"),
]


class SessionStart(BaseModel):
    """Start a booked session (``booking_id``), or an ad-hoc one (patient, station, parameters)."""

    model_config = _IN

    booking_id: int | None = None
    patient_id: int | None = None
    station_id: int | None = None
    parameters: ModeParameters | None = None
    controller: ControllerSettings = Field(default_factory=ControllerSettings)


class Reason(BaseModel):
    model_config = _IN

    reason: Annotated[str, Field(max_length=500)] = ""


_ROW = ConfigDict(from_attributes=True, frozen=True)
"""A record read from its ORM row (``model_validate(row)``), and not changed after."""


class FingerStatisticOut(BaseModel):
    """One finger over a run, as the paper's Table 3 (rad), plus reached flexion and
    repetitions; the API's, the reports' and the exports' one record of it."""

    model_config = _ROW

    finger: Finger
    samples: int
    max_error_rad: float | None
    mean_error_rad: float | None
    rmse_rad: float | None
    reached_flexion_rad: float | None
    repetitions: int


class SessionOut(BaseModel):
    id: int
    patient_id: int | None
    station_id: int | None
    booking_id: int | None
    mode: str
    controller: str
    settings: dict[str, Any]
    status: RunStatus
    started_at: datetime
    ended_at: datetime | None
    end_reason: str
    active_s: float | None = Field(
        description="time the glove was tracking (running, supervisor armed), s; the "
        "statistics are over this time only. ended_at - started_at also holds start-up "
        "and pauses. Set when the session ends."
    )
    fault: str | None = Field(default=None, description="the alarm that latched, while faulted")
    pause_reason: str | None = Field(
        default=None,
        description="why it is paused, while paused (a person, nobody watching, the mirror "
        "source gone quiet, a reset after a fault)",
    )
    progress_percent: float | None = Field(
        default=None,
        description="how much of the planned session is done, %, pauses not counted (live "
        "sessions with a planned end; 100 once completed)",
    )
    statistics: list[FingerStatisticOut]
    hand_model: HandModelOut | None = Field(
        default=None, description="the identified hand; null: the controller's nominal"
    )
    identifying: float | None = Field(
        default=None, description="while the hand is identified at the start: how far (0-1)"
    )


class ActiveRepetitionOut(BaseModel):
    """One finger in one scored repetition of an active session."""

    model_config = ConfigDict(from_attributes=True)

    repetition: int = Field(description="1-based")
    finger: Finger
    assistance: float = Field(description="the level the movement had, 0-1")
    next_assistance: float = Field(description="the level it leads to, 0-1")
    target_rad: float
    reached_rad: float | None = Field(description="the angle at the movement's deadline")
    shortfall: float = Field(description="missing of the movement, 0-1, as scored")
    success: bool
    initiated_by: Literal["patient", "glove"]
    t_s: float = Field(description="session time of the deadline, s")


class SafetyEventOut(BaseModel):
    """One stored safety event (``SafetyEventRecord``), for the API and the reports."""

    model_config = _ROW

    id: int
    at: datetime
    alarm: str
    priority: str
    message: str
    finger: str | None
    latched: bool


PainScore = Annotated[
    int, Field(ge=0, le=10, description="numeric rating scale, 0 none to 10 worst")
]


class SessionRecordIn(BaseModel):
    """The therapist's record of a session; every field replaces what was stored."""

    model_config = _IN

    notes: Annotated[str, Field(max_length=4000)] = ""
    pain_before_nrs: PainScore | None = None
    pain_after_nrs: PainScore | None = None


class SessionRecordOut(SessionRecordIn):
    run_id: int
    updated_at: datetime | None = Field(description="None until something was recorded")
    updated_by: str | None = Field(description="the full name of who recorded it last")


class StationCommandOut(BaseModel):
    """What a stop, pause or emergency stop by station did, from the server's memory (the
    database is not read: it answers even when the database is locked or wrong)."""

    station_id: int
    run_id: int
    status: str = Field(description="the session's status after the request")
    fault: str | None

"""Assessment sessions: what they need before they start, and what they store at their end.

An assessment (``hardware.assessment``) runs in the loop process like any session. Before
it starts, each finger its passive test or resistance index is to move must have a
confirmed range of motion (the glove never takes a finger past it by more than
:data:`~hardware.assessment.PASSIVE_MARGIN_RAD`); otherwise a 422 names the finger. When
it completes, everything it measured is stored in one transaction: the active and the
passive range of motion as two *unconfirmed* records (methods "glove, active" and "glove,
passive"), which sessions' limits use only once a therapist confirms them
(:func:`confirm_range`), and a resistance index row per finger. An assessment that does
not complete stores nothing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from sqlalchemy import null
from sqlalchemy.orm import Session

from backend.errors import ConflictError, InvalidFieldError
from backend.sessions.schemas import AssessmentParameters, ControllerSettings
from backend.storage.models import Patient, RangeOfMotionRecord, ResistanceRecord, User, utcnow
from hardware.assessment import AssessmentOutcome, make_assessment
from hardware.config import load_driver_config
from hardware.process import LoopSpec
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS, table2_arrays
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig

MIN_RANGE_RAD = 0.1
"""A confirmed flexion below this (5.7°) is no range to move a finger in."""
METHODS = {"active": "glove, active", "passive": "glove, passive"}


def confirmed_range(patient: Patient) -> RangeOfMotionRecord | None:
    """The newest range of motion a person entered or confirmed: what sessions are limited to."""
    confirmed = [r for r in patient.ranges if r.confirmed_at is not None]
    return max(confirmed, key=lambda r: r.measured_at) if confirmed else None


def patient_range(patient: Patient) -> tuple[FloatArray, FloatArray]:
    """The newest confirmed range of motion, or Table 2's when none was confirmed, rad."""
    rom = confirmed_range(patient)
    if rom is None:
        return table2_arrays()
    return np.asarray(rom.flexion_rad, dtype=np.float64), np.asarray(
        rom.extension_rad, dtype=np.float64
    )


def _require_ranges(patient: Patient, fingers: list[str], test: str) -> FloatArray:
    rom = confirmed_range(patient)
    for name in fingers:
        flexion = None if rom is None else rom.flexion_rad[FINGERS.index(name)]
        if flexion is None or not flexion >= MIN_RANGE_RAD:
            raise InvalidFieldError(
                "parameters.fingers",
                f"the {name} has no confirmed range of motion, which the {test} needs: enter "
                "one, or run the active test alone and confirm its record, first",
            )
    assert rom is not None  # fingers is never empty
    return np.asarray(rom.flexion_rad, dtype=np.float64)


def assessment_spec(
    driver: dict[str, Any],
    patient: Patient,
    params: AssessmentParameters,
    controller: ControllerSettings,
) -> LoopSpec:
    """The assessment's loop, or a 422 naming the first finger without a confirmed range."""
    tests = tuple(dict.fromkeys(params.tests))
    flexion, extension = patient_range(patient)
    if "passive_range" in tests:
        flexion = _require_ranges(patient, list(FINGERS), "passive range of motion")
    if "resistance" in tests:
        flexion = _require_ranges(patient, list(params.fingers), "resistance index")
    tested = np.array([name in params.fingers for name in FINGERS])
    protocol, setup, limits = make_assessment(
        tests,
        flexion,
        extension,
        tested,
        pam_model(PlantConfig.paper_twin()),
        controller.name,
        controller.nodes,
        controller.seed,
        params.passive_max_a_kpa,
        params.passive_max_b_kpa,
    )
    return LoopSpec(
        load_driver_config(driver), controller.name, setup, None, limits, protocol=protocol
    )


def _angles(values: list[float | None] | list[float]) -> list[float | None]:
    return [None if v is None or not math.isfinite(v) else round(float(v), 4) for v in values]


def store_outcome(db: Session, run_id: int, patient_id: int, outcome: AssessmentOutcome) -> None:
    """Everything a completed assessment measured (see the module docstring)."""
    now = utcnow()
    for kind, flexion, extension in (
        ("active", outcome.active_flexion_rad, outcome.active_extension_rad),
        ("passive", outcome.passive_flexion_rad, outcome.passive_extension_rad),
    ):
        if flexion is None or extension is None:
            continue
        db.add(
            RangeOfMotionRecord(
                patient_id=patient_id,
                measured_at=now,
                flexion_rad=_angles(flexion),
                extension_rad=_angles(extension),
                source=METHODS[kind],
                run_id=run_id,
                # NULL, not the column's default (confirmed on entry)
                confirmed_at=null(),
            )
        )
    for name, index in zip(FINGERS, outcome.resistance or [None] * N_FINGERS, strict=True):
        if index is None:
            continue
        db.add(
            ResistanceRecord(
                patient_id=patient_id,
                run_id=run_id,
                finger=name,
                measured_at=now,
                stiffness_n_m_rad=index.stiffness_n_m_rad,
                velocity_n_m_s_rad=index.velocity_n_m_s_rad,
                slow_kpa=index.slow_kpa,
                fast_kpa=index.fast_kpa,
                slow_rad_s=index.slow_rad_s,
                fast_rad_s=index.fast_rad_s,
            )
        )


def confirm_range(record: RangeOfMotionRecord, user: User) -> None:
    """A therapist confirms a measured range: from now on sessions may be limited to it.

    Raises:
        ConflictError: confirmed already, or a finger has no value in it.
    """
    if record.confirmed_at is not None:
        raise ConflictError(f"range of motion {record.id} is confirmed already")
    for name, f, e in zip(FINGERS, record.flexion_rad, record.extension_rad, strict=True):
        if f is None or e is None:
            raise ConflictError(
                f"range of motion {record.id} has no value for the {name} (the patient pushed "
                "against the glove): it cannot become the patient's range; measure again"
            )
    record.confirmed_at = utcnow()
    record.confirmed_by_id = user.id

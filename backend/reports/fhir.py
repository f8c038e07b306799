"""A patient's therapy as a FHIR Bundle for the hospital record (``docs/fhir.md``).

Built and validated with ``fhir.resources.R4B`` (FHIR 4.3.0): that package has R5 by
default, R4B and STU3, and no plain R4 module. The resources used here (Bundle, Patient,
Device, Practitioner, Encounter, Procedure, Observation), and every element of them that
we fill, are the same in R4 (4.0.1) and R4B, which is what makes the export an R4 export;
``docs/fhir.md`` says how that was checked (and what is not yet rechecked).

* the **Patient** is pseudonymous: the patient code as its only identifier, no name, no
  birth date, labelled ``PSEUDED``;
* an **Encounter** per session (the visit, ambulatory) and a **Practitioner** per therapist
  who started one (name only);
* a **Procedure** per session: SNOMED CT *exercise therapy*, with pamdash's own code for
  the glove session beside it, the hand treated, the therapist, the period, the settings;
  a start that failed is no session and has none;
* **Observations** per session and finger: the flexion reached and the tracking error
  (max, mean, RMS as components), degrees in UCUM (``deg``), the finger as a SNOMED CT
  body site; per session, the patient's pain before and after (LOINC 72514-3, 0-10)
  when the therapist recorded it; and per range-of-motion assessment and finger, flexion
  and extension; per resistance index a glove assessment measured (a finger's), its static
  and velocity-dependent parts (N·m/rad, N·m·s/rad; not a Modified Ashworth score); the
  therapist's notes are a second ``Procedure.note``;
* **Observations** (category ``survey``) per clinical scale entered: the Fugl-Meyer wrist
  and hand total with its part sums and items as components, the ARAT total, the Box and
  Block blocks of each hand, and per graded finger the Modified Ashworth grade;
* a **Device** per glove station used.

Standard codes where one exists (SNOMED CT for the procedure, its category, body sites and
range-of-motion assessments; HL7's observation categories, encounter class and security
label; UCUM units); pamdash's local code system
where none does (what the glove measures is not a goniometric range of motion, and no
LOINC code describes a controller's tracking error) or none could be verified here (the
clinical scales: ``docs/fhir.md`` says why no LOINC code is guessed).
"""

from __future__ import annotations

import math
import uuid
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any
from urllib.parse import quote

from fhir.resources.R4B.bundle import Bundle

from backend.reports.history import ScaleRecord, SessionRecord, TherapyHistory
from backend.scales.definitions import (
    FUGL_MEYER_PARTS,
    MAS_FINGERS,
    MAS_MEANING,
    SCALE_TITLES,
    fugl_meyer_totals,
)

FHIR_VERSION = "4.0"
"""The ``fhirVersion`` media-type parameter of the export: R4 (``docs/fhir.md``)."""
MEDIA_TYPE = "application/fhir+json"

SNOMED = "http://snomed.info/sct"
LOINC = "http://loinc.org"
UCUM = "http://unitsofmeasure.org"
OBSERVATION_CATEGORY = "http://terminology.hl7.org/CodeSystem/observation-category"
V3_OBSERVATION_VALUE = "http://terminology.hl7.org/CodeSystem/v3-ObservationValue"
V3_ACT_CODE = "http://terminology.hl7.org/CodeSystem/v3-ActCode"
AMBULATORY = ("AMB", "ambulatory")
SURVEY = {"system": OBSERVATION_CATEGORY, "code": "survey", "display": "Survey"}
EXAM = {"system": OBSERVATION_CATEGORY, "code": "exam", "display": "Exam"}
RANGE_OF_JOINT_MOVEMENT = ("364564000", "Range of joint movement (observable entity)")
PAIN_NRS = ("72514-3", "Pain severity - 0-10 verbal numeric rating [Score] - Reported")

EXERCISE_THERAPY = ("229065009", "Exercise therapy (regime/therapy)")
THERAPEUTIC_PROCEDURE = ("277132007", "Therapeutic procedure (procedure)")
HAND = {
    "right": ("78791008", "Structure of right hand (body structure)"),
    "left": ("85151006", "Structure of left hand (body structure)"),
}
FINGER_SITES = {
    "thumb": ("76505004", "Thumb structure (body structure)"),
    "index": ("83738005", "Index finger structure (body structure)"),
    "middle": ("65531009", "Middle finger structure (body structure)"),
    "ring": ("82002001", "Ring finger structure (body structure)"),
    "little": ("12406000", "Little finger structure (body structure)"),
}
LOCAL_CODES: dict[str, str] = {
    "glove-passive-session": "Passive flexion and extension of the fingers by a soft "
    "robotic glove (pamdash session)",
    "glove-mirror-session": "Mirror therapy with a soft robotic glove (pamdash session)",
    "reached-flexion": "Flexion the glove moved the finger to during a session",
    "tracking-error": "Tracking error of the glove's controller: desired minus measured angle",
    "tracking-error-max": "Largest absolute tracking error over the session",
    "tracking-error-mean": "Mean absolute tracking error over the session",
    "tracking-error-rms": "Root-mean-square tracking error over the session",
    "finger-range-of-motion": "Range of motion of a finger (assessment)",
    "flexion": "Flexion",
    "extension": "Extension",
    "glove-resistance-index": "Resistance index of a finger measured by a soft robotic glove "
    "(static and velocity-dependent parts); not a Modified Ashworth score",
    "resistance-static": "Static part of the resistance index: the finger's stiffness",
    "resistance-velocity": "Velocity-dependent part of the resistance index: resistance "
    "growing with the stretch's speed (a spasticity indicator)",
    "soft-robotic-glove": "Soft robotic glove with pneumatic finger actuators",
    "fugl-meyer-wrist-hand": "Fugl-Meyer assessment, upper extremity: wrist and hand parts, "
    "12 items each 0-2, total 0-24",
    "fugl-meyer-wrist": "Fugl-Meyer wrist part: 5 items, 0-10",
    "fugl-meyer-hand": "Fugl-Meyer hand part: 7 items, 0-14",
    **{
        f"fugl-meyer-{part}-{item.key}": f"Fugl-Meyer {part}: {item.label}"
        for part, items in FUGL_MEYER_PARTS.items()
        for item in items
    },
    "arat-total": "Action Research Arm Test, total of 19 items each 0-3: 0-57",
    "box-and-block": "Box and Block Test: blocks moved in 60 s, each hand",
    "box-and-block-affected": "Box and Block Test, affected hand: blocks moved in 60 s",
    "box-and-block-unaffected": "Box and Block Test, other hand: blocks moved in 60 s",
    "modified-ashworth-finger-flexors": "Modified Ashworth Scale grade of a finger's flexors",
    **{f"mas-{grade}": f"Modified Ashworth grade {grade}: {m}" for grade, m in MAS_MEANING.items()},
}
"""pamdash's own codes, in the code system :func:`systems` names ``codes``. The clinical
scales' are local too: no LOINC code for them could be confirmed here (``docs/fhir.md``)."""

PROCEDURE_STATUS = {
    "completed": "completed",
    "aborted": "stopped",
    "faulted": "stopped",
    "running": "in-progress",
    "paused": "in-progress",
}
ENCOUNTER_STATUS = {
    "completed": "finished",
    "aborted": "finished",
    "faulted": "finished",
    "running": "in-progress",
    "paused": "onleave",
}
"""The visit is over once the session has ended, however it ended (the Procedure says)."""


def systems(base: str) -> dict[str, str]:
    """The identifier and code systems under ``base`` (``Settings.fhir_system_base``)."""
    join = ":" if base.startswith("urn:") else "/"
    names = (
        "codes",
        "patient-code",
        "session",
        "encounter",
        "observation",
        "station",
        "practitioner",
        "export",
    )
    return {name: f"{base.rstrip('/:')}{join}{name}" for name in names}


def _coding(system: str, code: tuple[str, str] | str) -> dict[str, str]:
    if isinstance(code, tuple):
        return {"system": system, "code": code[0], "display": code[1]}
    return {"system": system, "code": code, "display": LOCAL_CODES[code]}


def _degrees(rad: float) -> dict[str, Any]:
    return {"value": round(math.degrees(rad), 2), "unit": "°", "system": UCUM, "code": "deg"}


def _ucum(value: float, unit: str, code: str) -> dict[str, Any]:
    """A Quantity in UCUM ``code``, shown as ``unit``."""
    return {"value": value, "unit": unit, "system": UCUM, "code": code}


def _score(value: int) -> dict[str, Any]:
    return _ucum(value, "score", "{score}")


def _blocks(value: int) -> dict[str, Any]:
    return _ucum(value, "blocks", "{blocks}")


def _instant(at: datetime) -> str:
    return at.astimezone(UTC).isoformat()


def _period(s: SessionRecord) -> dict[str, str]:
    period = {"start": _instant(s.started_at)}
    if s.ended_at is not None:
        period["end"] = _instant(s.ended_at)
    return period


class _Builder:
    def __init__(self, history: TherapyHistory, base: str, transaction: bool) -> None:
        self.history = history
        self.sys = systems(base)
        self.base = base
        self.transaction = transaction
        self.entries: list[dict[str, Any]] = []
        self.shared: set[str] = set()
        """Keys of the entries several sessions share (a glove, a therapist)."""

    def url(self, key: str) -> str:
        """A stable ``urn:uuid`` for what ``key`` names: the same export twice gives the
        same references."""
        return f"urn:uuid:{uuid.uuid5(uuid.NAMESPACE_URL, f'{self.base}/{key}')}"

    def local(self, code: str) -> dict[str, str]:
        return _coding(self.sys["codes"], code)

    def add(self, key: str, resource: dict[str, Any]) -> str:
        full_url = self.url(key)
        entry: dict[str, Any] = {"fullUrl": full_url, "resource": resource}
        if self.transaction:
            # Conditional update on the identifier: sending the same export twice updates
            # the same resources instead of making copies.
            ident = resource["identifier"][0]
            query = quote(f"{ident['system']}|{ident['value']}", safe=":/|")
            entry["request"] = {
                "method": "PUT",
                "url": f"{resource['resourceType']}?identifier={query}",
            }
        self.entries.append(entry)
        return full_url

    def identifier(self, system: str, value: str) -> list[dict[str, str]]:
        return [{"system": self.sys[system], "value": value}]

    # -- resources ---------------------------------------------------------------------------

    def patient(self) -> str:
        p = self.history.patient
        return self.add(
            f"patient/{p.code}",
            {
                "resourceType": "Patient",
                "meta": {
                    "security": [
                        {
                            "system": V3_OBSERVATION_VALUE,
                            "code": "PSEUDED",
                            "display": "pseudonymized",
                        }
                    ]
                },
                "identifier": self.identifier("patient-code", p.code),
                "active": True,
            },
        )

    def add_once(self, key: str, resource: Callable[[], dict[str, Any]]) -> str:
        """The entry for ``key``, added the first time a session refers to it."""
        if key not in self.shared:
            self.shared.add(key)
            self.add(key, resource())
        return self.url(key)

    def device(self, s: SessionRecord) -> str | None:
        if s.station_id is None:
            return None
        return self.add_once(
            f"station/{s.station_id}",
            lambda: {
                "resourceType": "Device",
                "identifier": self.identifier("station", str(s.station_id)),
                "status": "active",
                "deviceName": [{"name": s.station, "type": "user-friendly-name"}],
                "type": {"coding": [self.local("soft-robotic-glove")]},
            },
        )

    def practitioner(self, s: SessionRecord) -> str | None:
        """The therapist who started the session, by name and account; no other details
        (pamdash holds none)."""
        if s.therapist_id is None:
            return None
        return self.add_once(
            f"practitioner/{s.therapist_id}",
            lambda: {
                "resourceType": "Practitioner",
                "identifier": self.identifier("practitioner", str(s.therapist_id)),
                "active": True,
                "name": [{"text": s.therapist}],
            },
        )

    def encounter(self, s: SessionRecord, patient: str, practitioner: str | None) -> str:
        """The visit the session took place in: one per session, ambulatory."""
        resource: dict[str, Any] = {
            "resourceType": "Encounter",
            "identifier": self.identifier("encounter", str(s.id)),
            "status": ENCOUNTER_STATUS.get(s.status, "unknown"),
            "class": _coding(V3_ACT_CODE, AMBULATORY),
            "subject": {"reference": patient},
            "period": _period(s),
        }
        if practitioner is not None:
            resource["participant"] = [{"individual": {"reference": practitioner}}]
        return self.add(f"encounter/{s.id}", resource)

    def procedure(
        self,
        s: SessionRecord,
        patient: str,
        device: str | None,
        encounter: str,
        practitioner: str | None,
    ) -> str:
        side = self.history.patient.affected_side
        kind = "glove-mirror-session" if s.mode == "mirror" else "glove-passive-session"
        planned = s.planned_repetitions
        resource: dict[str, Any] = {
            "resourceType": "Procedure",
            "identifier": self.identifier("session", str(s.id)),
            "status": PROCEDURE_STATUS.get(s.status, "unknown"),
            "category": {"coding": [_coding(SNOMED, THERAPEUTIC_PROCEDURE)]},
            "code": {
                "coding": [_coding(SNOMED, EXERCISE_THERAPY), self.local(kind)],
                "text": LOCAL_CODES[kind],
            },
            "subject": {"reference": patient},
            "encounter": {"reference": encounter},
            "performedPeriod": _period(s),
            "note": [{"text": _settings_text(s)}],
        }
        note = s.clinical
        if note is not None and note.notes:
            resource["note"].append(
                {
                    "authorString": note.recorded_by,
                    "time": _instant(note.recorded_at),
                    "text": note.notes,
                }
            )
        if s.status in ("aborted", "faulted"):
            resource["statusReason"] = {"text": s.end_reason or f"session {s.status}"}
        if practitioner is not None:
            resource["performer"] = [{"actor": {"reference": practitioner, "display": s.therapist}}]
        if side in HAND:
            resource["bodySite"] = [
                {"coding": [_coding(SNOMED, HAND[side])], "text": f"{side} hand"}
            ]
        if device is not None:
            resource["usedReference"] = [{"reference": device}]
        if s.ended:
            cycles = _count(planned if planned else s.repetitions, "repetition")
            done = f"{s.repetitions} of {cycles} planned" if planned else cycles
            resource["outcome"] = {"text": f"{done}; {_count(len(s.events), 'safety event')}"}
        return self.add(f"session/{s.id}", resource)

    def pain_observations(
        self, s: SessionRecord, patient: str, procedure: str, encounter: str
    ) -> None:
        """The patient's pain before and after the session (0-10, LOINC 72514-3)."""
        note = s.clinical
        if note is None:
            return
        for when, score, at in (
            ("before", note.pain_before_nrs, s.started_at),
            ("after", note.pain_after_nrs, s.ended_at or note.recorded_at),
        ):
            if score is None:
                continue
            key = f"session-{s.id}-pain-{when}"
            self.add(
                f"observation/{key}",
                {
                    "resourceType": "Observation",
                    "identifier": self.identifier("observation", key),
                    "status": "final",
                    "category": [{"coding": [SURVEY]}],
                    "code": {
                        "coding": [_coding(LOINC, PAIN_NRS)],
                        "text": f"Pain, 0-10 numeric rating, {when} the session",
                    },
                    "subject": {"reference": patient},
                    "encounter": {"reference": encounter},
                    "partOf": [{"reference": procedure}],
                    "effectiveDateTime": _instant(at),
                    "valueInteger": score,
                },
            )

    def finger_site(self, finger: str) -> dict[str, Any]:
        side = self.history.patient.affected_side
        return {"coding": [_coding(SNOMED, FINGER_SITES[finger])], "text": f"{side} {finger}"}

    def session_observations(
        self, s: SessionRecord, patient: str, procedure: str, device: str | None, encounter: str
    ) -> None:
        if not s.ended:
            return
        common: dict[str, Any] = {
            "resourceType": "Observation",
            "status": "final",
            "category": [
                {
                    "coding": [
                        {"system": OBSERVATION_CATEGORY, "code": "therapy", "display": "Therapy"}
                    ]
                }
            ],
            "subject": {"reference": patient},
            "encounter": {"reference": encounter},
            "partOf": [{"reference": procedure}],
            "effectivePeriod": _period(s),
            "method": {"text": "flex sensor of the glove, during the session"},
        }
        if device is not None:
            common["device"] = {"reference": device}
        for r in s.exercised:
            site = self.finger_site(r.finger)
            if r.reached_flexion_rad is not None:
                key = f"session-{s.id}-{r.finger}-reached-flexion"
                self.add(
                    f"observation/{key}",
                    {
                        **common,
                        "identifier": self.identifier("observation", key),
                        "code": {
                            "coding": [self.local("reached-flexion")],
                            "text": f"Flexion reached, {r.finger}",
                        },
                        "bodySite": site,
                        "valueQuantity": _degrees(r.reached_flexion_rad),
                    },
                )
            parts = [
                ("tracking-error-max", r.max_error_rad),
                ("tracking-error-mean", r.mean_error_rad),
                ("tracking-error-rms", r.rmse_rad),
            ]
            components = [
                {"code": {"coding": [self.local(code)]}, "valueQuantity": _degrees(value)}
                for code, value in parts
                if value is not None
            ]
            if components:
                key = f"session-{s.id}-{r.finger}-tracking-error"
                self.add(
                    f"observation/{key}",
                    {
                        **common,
                        "identifier": self.identifier("observation", key),
                        "code": {
                            "coding": [self.local("tracking-error")],
                            "text": f"Tracking error, {r.finger}",
                        },
                        "bodySite": site,
                        "component": components,
                    },
                )

    def patient_observation(self, key: str, resource: dict[str, Any]) -> None:
        """An Observation of the patient outside a session, identified by the patient's
        code and ``key``."""
        code = self.history.patient.code
        self.add(
            f"observation/{code}/{key}",
            {"identifier": self.identifier("observation", f"{code}-{key}"), **resource},
        )

    def assessments(self, patient: str) -> None:
        for k, r in enumerate(self.history.ranges):
            for finger, flexion, extension in zip(
                FINGER_SITES, r.flexion_rad, r.extension_rad, strict=False
            ):
                key = f"range-of-motion-{r.measured_at.astimezone(UTC):%Y%m%dT%H%M%S}-{k}-{finger}"
                self.patient_observation(
                    key,
                    {
                        "resourceType": "Observation",
                        "status": "final",
                        "category": [{"coding": [EXAM]}],
                        "code": {
                            "coding": [
                                _coding(SNOMED, RANGE_OF_JOINT_MOVEMENT),
                                self.local("finger-range-of-motion"),
                            ],
                            "text": f"Range of motion, {finger}",
                        },
                        "subject": {"reference": patient},
                        "effectiveDateTime": _instant(r.measured_at),
                        "bodySite": self.finger_site(finger),
                        "method": {"text": r.source},
                        "component": [
                            {
                                "code": {"coding": [self.local("flexion")]},
                                "valueQuantity": _degrees(flexion),
                            },
                            {
                                "code": {"coding": [self.local("extension")]},
                                "valueQuantity": _degrees(extension),
                            },
                        ],
                    },
                )

    def resistance_observations(self, patient: str) -> None:
        """An Observation per resistance index a glove assessment measured (a finger's,
        ``docs/assessments.md``): category ``exam``, its static and velocity-dependent
        parts as components. The assessment session is a measurement, not a Procedure of
        the Bundle, so its id is named in ``method.text`` rather than referred to."""
        for r in self.history.resistance:
            session = "" if r.run_id is None else f" (assessment session {r.run_id})"
            self.patient_observation(
                f"resistance-{r.id}",
                {
                    "resourceType": "Observation",
                    "status": "final",
                    "category": [{"coding": [EXAM]}],
                    "code": self._code(
                        "glove-resistance-index",
                        f"Resistance index, {r.finger} (glove; not a Modified Ashworth score)",
                    ),
                    "subject": {"reference": patient},
                    "effectiveDateTime": _instant(r.measured_at),
                    "bodySite": self.finger_site(r.finger),
                    "method": {
                        "text": f"{r.method}{session}: extended at {r.slow_rad_s:.2f} and "
                        f"{r.fast_rad_s:.2f} rad/s, taking {r.slow_kpa:.1f} and "
                        f"{r.fast_kpa:.1f} kPa of chamber A beyond the glove alone"
                    },
                    "component": [
                        {
                            "code": {"coding": [self.local("resistance-static")]},
                            "valueQuantity": _ucum(
                                round(r.stiffness_n_m_rad, 5), "N·m/rad", "N.m/rad"
                            ),
                        },
                        {
                            "code": {"coding": [self.local("resistance-velocity")]},
                            "valueQuantity": _ucum(
                                round(r.velocity_n_m_s_rad, 5), "N·m·s/rad", "N.m.s/rad"
                            ),
                        },
                    ],
                },
            )

    def scale_observations(self, patient: str) -> None:
        """An Observation per clinical scale entered (per finger for the Modified
        Ashworth): category ``survey``, the scores as pamdash stores them."""
        side = self.history.patient.affected_side
        hand = {"coding": [_coding(SNOMED, HAND[side])], "text": f"{side} hand"}
        for r in self.history.scales:
            common: dict[str, Any] = {
                "resourceType": "Observation",
                "status": "final",
                "category": [{"coding": [SURVEY]}],
                "subject": {"reference": patient},
                "effectiveDateTime": _instant(r.assessed_at),
            }
            if r.notes:
                common["note"] = [{"text": r.notes}]
            for suffix, resource in self._scale_resources(r, hand):
                self.patient_observation(f"scale-{r.id}{suffix}", {**common, **resource})

    def _scale_resources(
        self, r: ScaleRecord, hand: dict[str, Any]
    ) -> list[tuple[str, dict[str, Any]]]:
        """(identifier suffix, the Observation's own elements) of one entry."""
        title = SCALE_TITLES[r.scale]
        if r.scale == "fugl-meyer":
            sums = fugl_meyer_totals(r.scores)
            parts = [
                {
                    "code": {"coding": [self.local(f"fugl-meyer-{part}")]},
                    "valueQuantity": _score(sums[f"{part}_total"]),
                }
                for part in FUGL_MEYER_PARTS
            ]
            items = [
                {
                    "code": {"coding": [self.local(f"fugl-meyer-{part}-{item.key}")]},
                    "valueInteger": r.scores[part][item.key],
                }
                for part, of_part in FUGL_MEYER_PARTS.items()
                for item in of_part
            ]
            code, value = "fugl-meyer-wrist-hand", {"valueQuantity": _score(sums["total"])}
            return [
                (
                    "",
                    {
                        "code": self._code(code, title),
                        "bodySite": hand,
                        **value,
                        "component": parts + items,
                    },
                )
            ]
        if r.scale == "arat":
            value = {"valueQuantity": _score(r.scores["total"])}
            return [("", {"code": self._code("arat-total", title), "bodySite": hand, **value})]
        if r.scale == "box-and-block":
            components = [
                {
                    "code": {"coding": [self.local(f"box-and-block-{which}")]},
                    "valueQuantity": _blocks(r.scores[f"{which}_blocks"]),
                }
                for which in ("affected", "unaffected")
            ]
            return [("", {"code": self._code("box-and-block", title), "component": components})]
        grades: dict[str, str | None] = r.scores["fingers"]
        return [
            (
                f"-{finger}",
                {
                    "code": self._code("modified-ashworth-finger-flexors", f"{title}, {finger}"),
                    "bodySite": self.finger_site(finger),
                    "valueCodeableConcept": {
                        "coding": [self.local(f"mas-{grade}")],
                        "text": grade,
                    },
                },
            )
            for finger in MAS_FINGERS
            if (grade := grades[finger]) is not None
        ]

    def _code(self, code: str, text: str) -> dict[str, Any]:
        return {"coding": [self.local(code)], "text": text}

    def build(self) -> Bundle:
        patient = self.patient()
        for s in self.history.sessions:
            device = self.device(s)
            practitioner = self.practitioner(s)
            encounter = self.encounter(s, patient, practitioner)
            procedure = self.procedure(s, patient, device, encounter, practitioner)
            self.session_observations(s, patient, procedure, device, encounter)
            self.pain_observations(s, patient, procedure, encounter)
        self.assessments(patient)
        self.resistance_observations(patient)
        self.scale_observations(patient)
        return Bundle.model_validate(
            {
                "resourceType": "Bundle",
                "identifier": {"system": self.sys["export"], "value": str(uuid.uuid4())},
                "type": "transaction" if self.transaction else "collection",
                "timestamp": _instant(datetime.now(UTC)),
                "entry": self.entries,
            }
        )


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _settings_text(s: SessionRecord) -> str:
    p = s.parameters
    parts = [f"mode {s.mode}"]
    peaks = s.finger_peaks_rad
    if peaks and len(set(peaks.values())) > 1:
        parts.append(
            "peak flexion "
            + ", ".join(f"{f} {math.degrees(v):.1f}° ({v:.3f} rad)" for f, v in peaks.items())
        )
    elif s.peak_rad is not None:
        parts.append(f"peak flexion {math.degrees(s.peak_rad):.1f}° ({s.peak_rad:.3f} rad)")
    if s.period_s is not None:
        parts.append(f"cycle {s.period_s:g} s")
    if s.planned_repetitions is not None:
        parts.append(f"{_count(s.planned_repetitions, 'repetition')} planned")
    if "fingers" in p or s.mode == "passive":
        parts.append("fingers " + ", ".join(s.fingers))
    parts.append(f"controller {s.controller}")
    parts.append(f"station {s.station}")
    if s.events:
        latched = sum(e.latched for e in s.events)
        parts.append(f"{_count(len(s.events), 'safety event')} ({latched} stopped the glove)")
    return "pamdash session: " + "; ".join(parts) + "."


def therapy_bundle(history: TherapyHistory, base: str, transaction: bool = False) -> Bundle:
    """The Bundle (``collection``, or ``transaction`` to post to a FHIR server) of
    ``history``: validated by ``fhir.resources.R4B`` as it is built."""
    return _Builder(history, base, transaction).build()


def bundle_json(bundle: Bundle) -> str:
    """The Bundle as FHIR JSON."""
    return bundle.model_dump_json(indent=1)

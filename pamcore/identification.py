"""Fitting the twin to a glove: the identification protocol, recordings, and the fit.

* :func:`identification_commands` is the excitation protocol a lab runs on the worn glove
  (open loop on pressure, through the safety supervisor): per chamber, pressure steps, a
  staircase up and down, and slow sweeps with a minor loop; then a validation part of
  random holds on both chambers that the fit holds back. About 4.5 minutes.
* :func:`read_recording` reads the session samples CSV the server exports
  (``GET /sessions/{id}/samples?format=csv``) and checks it can be fitted, with one-line
  errors (:class:`RecordingError`) naming the file, column or finger.
* :func:`fit_twin` fits, per finger, the parameters a recording can tell, by replaying the
  recorded commands through the twin's compiled kernels (:func:`pamcore.plant.replay_commands`,
  :func:`pamcore.plant.replay_pressures`) and minimising the prediction error with
  :func:`scipy.optimize.least_squares`:

  - the pressure path (valve, fill and vent time constants, dead band, rate limits) from
    command to measured chamber pressure, as the sensor reads the pump's ripple (clipped at
    0, correlated in time: :func:`_sensor_mean`, :func:`_whiten`);
  - the mechanics (the finger's flexion and extension stiffness and damping, the
    hysteresis torque and width) from measured pressure to measured angle;
  - the sensor noise and the pressure ripple from the residuals.

  Everything else (geometry, the PAM's calibrated factors, inertias, spasticity, the
  quantisation) is kept from a base plant: see :data:`FIXED_REASONS`.

``docs/plant.md`` ("Fitting the twin to a real glove") walks a lab through it.
"""

from __future__ import annotations

import csv
import itertools
import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.special import ndtr

from pamcore.exceptions import PamcoreError, require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import CHAMBER_A_MAX_KPA, CHAMBER_B_MAX_KPA, FINGERS, N_FINGERS
from pamcore.plant import (
    FASTEST_RATE,
    FINGER_DAMPING,
    FINGER_INERTIA,
    HYST_TORQUE,
    HYST_WIDTH,
    K_EXT,
    K_FLEX,
    RATE_FILL,
    RATE_VENT,
    TAU_FILL,
    TAU_VALVE,
    TAU_VENT,
    VALVE_DEADBAND,
    fastest_rate,
    pack_parameters,
    replay_commands,
    replay_pressures,
)
from pamcore.plant_config import FINGER_FIELDS, FingerPlantConfig, PlantConfig

# -- the excitation protocol ---------------------------------------------------------------

IDENTIFICATION_MAX_A_KPA = 150.0
"""Default top of chamber A's excitation: on the paper twin 150 kPa bends each finger to
about 85 % of Table 2's flexion, so the protocol stays inside the patient's range with
room for a stiffer or weaker glove; the supervisor's range hold stops it at the range."""
IDENTIFICATION_MAX_B_KPA = 50.0
"""Default top of chamber B's excitation: 60 kPa, chamber B's maximum, takes the paper
twin's fingers exactly to Table 2's extension, the edge of the patient's range, where the
supervisor's range hold and the push against it make the pressure swing (its oscillation
alarm then vents); 50 kPa stays inside, at about 85 % of the extension."""
PROTOCOL_DT_S = 0.01
PROTOCOL_RISE_KPA_S = 100.0
"""Fastest rise of a protocol command (a fall, a vent, is a step): a rise through the
supervisor's 600 kPa/s ramp excites the chamber well above 1 Hz, which together with the
pump ripple reads to the supervisor's oscillation alarm as a swing; 100 kPa/s does not."""
MAX_PROTOCOL_S = 300.0


@dataclass(frozen=True)
class ExcitationSchedule:
    """Commanded chamber pressures, kPa, ``(n, 5)`` each, at times ``t_s`` ``(n,)``.

    ``fit_until_s`` ends the part the fit learns from; the rest (random holds on both
    chambers) is what a fit with the default hold-back fraction checks its prediction on.
    """

    t_s: FloatArray
    command_a_kpa: FloatArray
    command_b_kpa: FloatArray
    fit_until_s: float

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] + (self.t_s[1] - self.t_s[0]))


def _holds(levels: FloatArray, hold_s: float, dt_s: float) -> FloatArray:
    """Each row of ``levels`` ``(m, 5)`` held for ``hold_s``: ``(m·steps, 5)``."""
    return np.repeat(levels, round(hold_s / dt_s), axis=0)


def _ramp(points: Sequence[float], leg_s: float, dt_s: float) -> FloatArray:
    """Piecewise-linear through ``points`` (fractions), ``leg_s`` per leg: ``(n,)``."""
    per = round(leg_s / dt_s)
    legs = [np.linspace(a, b, per, endpoint=False) for a, b in itertools.pairwise(points)]
    return np.concatenate(legs)


def identification_commands(
    max_a_kpa: FloatArray | float = IDENTIFICATION_MAX_A_KPA,
    max_b_kpa: FloatArray | float = IDENTIFICATION_MAX_B_KPA,
    dt_s: float = PROTOCOL_DT_S,
    seed: int = 0,
    rise_kpa_s: float = PROTOCOL_RISE_KPA_S,
) -> ExcitationSchedule:
    """The identification protocol for five fingers, open loop on pressure.

    In order (every finger at once, each to its own maximum):

    1. 2 s at rest, vented;
    2. chamber A steps to 1/3, 2/3, 1, 1/2 and 1/6 of ``max_a_kpa``, each held 2.5 s and
       vented 2.5 s: the pressure path's fill and vent dynamics, the finger's time constant;
    3. chamber A's staircase, seven levels up and back down, 3 s each: the static gain,
       the hysteresis loop and the valve's dead band (the chamber settles half a band
       below a rising command and above a falling one);
    4. chamber A's slow sweeps, 0 → max → 0 and 0 → 1/2 → 1/4 → 3/4 → 0, 20 s each: the
       hysteresis loop with a minor loop, which sets its width;
    5. to 4. likewise on chamber B (steps to 1/3, 2/3, 1, 1/2 of ``max_b_kpa``; five levels
       each way; sweeps of 16 s);
    6. chamber A and B alternately at half their maximum, 3 s each, three times: the
       passage through the straight finger, where the finger's stiffness changes;
    7. validation, about a third as long as 1-6: random levels on one chamber at a time
       (uniform up to its maximum, drawn from ``seed``), 2.5 s each, then 2 s vented.

    A rise is a ramp of ``rise_kpa_s`` (the supervisor's own limit is 600 kPa/s), a fall
    a step; the recording keeps what the supervisor sent. Total 272 s at the defaults.

    Args:
        max_a_kpa: chamber A's top, kPa, ``(5,)`` or one for all (at most 180): choose it
            so the finger stays within the patient's measured flexion.
        max_b_kpa: chamber B's top, kPa (at most 60), likewise within the patient's extension.
        dt_s: sample period, s.
        seed: seed of the validation part's levels.
        rise_kpa_s: fastest rise of a command, kPa/s.
    """
    a_max = np.broadcast_to(np.asarray(max_a_kpa, dtype=np.float64), (N_FINGERS,))
    b_max = np.broadcast_to(np.asarray(max_b_kpa, dtype=np.float64), (N_FINGERS,))
    for name, arr, cap in (
        ("max_a_kpa", a_max, CHAMBER_A_MAX_KPA),
        ("max_b_kpa", b_max, CHAMBER_B_MAX_KPA),
    ):
        for v in arr:
            require_finite_in_range(name, float(v), 10.0, cap)
    require_finite_in_range("dt_s", dt_s, 0.001, 0.02)
    require_finite_in_range("rise_kpa_s", rise_kpa_s, 10.0, 600.0)

    def chamber(
        top: FloatArray,
        steps: Sequence[float],
        levels: int,
        sweep_s: float,
    ) -> FloatArray:
        frac = np.array([f for s in steps for f in (s, 0.0)])[:, None]
        stair = np.r_[np.arange(levels + 1), np.arange(levels - 1, -1, -1)] / levels
        sweep = np.r_[
            _ramp([0, 1, 0], sweep_s / 2, dt_s), _ramp([0, 0.5, 0.25, 0.75, 0], sweep_s / 4, dt_s)
        ]
        return np.concatenate(
            [
                _holds(frac * top, 2.5, dt_s),
                _holds(stair[:, None] * top, 3.0, dt_s),
                sweep[:, None] * top,
            ]
        )

    rest = np.zeros((round(2.0 / dt_s), N_FINGERS))
    part_a = chamber(a_max, (1 / 3, 2 / 3, 1.0, 0.5, 1 / 6), 6, 20.0)
    part_b = chamber(b_max, (1 / 3, 2 / 3, 1.0, 0.5), 4, 16.0)
    alternate = np.tile(np.repeat(np.eye(2), round(3.0 / dt_s), axis=0), (3, 1)) * 0.5
    a = np.concatenate([rest, part_a, np.zeros_like(part_b), alternate[:, :1] * a_max])
    b = np.concatenate([rest, np.zeros_like(part_a), part_b, alternate[:, 1:] * b_max])
    fit_until = a.shape[0] * dt_s
    rng = np.random.default_rng(seed)
    holds = round(fit_until / 3.0 / 2.5)
    use_a = (np.arange(holds) % 2 == 0)[:, None] & np.ones(N_FINGERS, dtype=bool)
    level = rng.uniform(0.1, 1.0, (holds, N_FINGERS))
    a = np.concatenate([a, _holds(np.where(use_a, level * a_max, 0.0), 2.5, dt_s), rest])
    b = np.concatenate([b, _holds(np.where(use_a, 0.0, level * b_max), 2.5, dt_s), rest])
    t = np.arange(a.shape[0], dtype=np.float64) * dt_s
    return ExcitationSchedule(
        t, _rise_limited(a, t, rise_kpa_s), _rise_limited(b, t, rise_kpa_s), fit_until
    )


def _rise_limited(command: FloatArray, t_s: FloatArray, rate_kpa_s: float) -> FloatArray:
    """``command`` rising at most ``rate_kpa_s``, falling at once: y_k = min(u_k, y_k-1 + r·dt),
    in closed form y_k = r·t_k + min over j ≤ k of (u_j - r·t_j)."""
    ramp = rate_kpa_s * t_s[:, None]
    return np.asarray(ramp + np.minimum.accumulate(command - ramp, axis=0), dtype=np.float64)


# -- recordings ------------------------------------------------------------------------------

RECORDING_CHANNELS: tuple[str, ...] = (
    "desired_rad",
    "measured_rad",
    "command_a_kpa",
    "command_b_kpa",
    "pressure_a_kpa",
    "pressure_b_kpa",
)
"""The session samples CSV's channels, in its column order (``backend.reports.exports``)."""
RECORDING_COLUMNS: tuple[str, ...] = (
    "t_s",
    *(f"{finger}_{name}" for name in RECORDING_CHANNELS for finger in FINGERS),
)
"""``t_s``, then each channel for each finger, as the server's samples CSV."""

MIN_RATE_HZ = 50.0
MAX_RATE_HZ = 1000.0
MAX_INTERVAL_RATIO = 3.0
"""An interval longer than this many median intervals, and than :data:`MAX_GAP_S`, is a
gap the replay does not bridge. A shorter one (a real-time loop late by a few periods,
the valves holding their last command meanwhile) is replayed as it happened: the command
held over it, the plant stepped with as many sub-steps as its length needs."""
MIN_DURATION_S = 60.0
MAX_GAP_S = 0.1
"""Readings missing for longer than this are a NaN stretch the fit refuses; shorter gaps
are left out of the residuals (and the pressures bridged linearly for the mechanics)."""
MIN_EXCITATION_A_KPA = 30.0
MIN_EXCITATION_B_KPA = 10.0
VENTED_AT_START_KPA = 5.0
VENTED_WINDOW_S = 1.0
"""A recording starts vented: over its first second (the protocol rests 2 s), each chamber's
median reading is below :data:`VENTED_AT_START_KPA`. The median, not the largest reading: a
vented chamber's sensor reads its ripple (standard deviation 2 kPa on the rig) clipped at 0,
whose peaks pass 5 kPa now and then."""


class RecordingError(PamcoreError, ValueError):
    """A recording the fit cannot use; the message is one line naming what is wrong."""


@dataclass(frozen=True)
class Recording:
    """One session's samples: times ``t_s`` ``(n,)`` s and each channel ``(n, 5)``.

    A missing reading is NaN. ``source`` names it in messages (the file's path).
    """

    source: str
    t_s: FloatArray
    channels: dict[str, FloatArray]

    def __post_init__(self) -> None:
        n = self.t_s.shape[0]
        for name in RECORDING_CHANNELS:
            if self.channels[name].shape != (n, N_FINGERS):
                raise ValueError(f"channel {name} must be ({n}, {N_FINGERS})")


def _number(text: str) -> float:
    return float(text) if text else math.nan


def read_recording(path: str | Path) -> Recording:
    """A session samples CSV, checked for the fit (:func:`check_recording`).

    Raises:
        RecordingError: naming the file and what is wrong.
    """
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
        raise RecordingError(f"{p}: cannot read: {reason}") from None
    except csv.Error as exc:
        raise RecordingError(f"{p}: not a CSV file: {exc}") from None
    if not rows:
        raise RecordingError(f"{p}: empty; a session samples CSV starts with its header")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in RECORDING_COLUMNS if c not in header]
    if missing:
        raise RecordingError(
            f"{p}: missing column {missing[0]}"
            + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
            + "; the fit needs the session samples CSV's columns: t_s and, per finger, "
            + ", ".join(f"{{finger}}_{c}" for c in RECORDING_CHANNELS)
        )
    cols = [header.index(c) for c in RECORDING_COLUMNS]
    values = np.empty((len(rows) - 1, len(cols)))
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise RecordingError(
                f"{p}: line {line} has {len(row)} fields, the header {len(header)}"
            )
        try:
            values[line - 2] = [_number(row[c]) for c in cols]
        except ValueError:
            bad = next(c for c in cols if not _is_number(row[c]))
            raise RecordingError(
                f"{p}: line {line}, column {header[bad]}: {row[bad]!r} is not a number"
            ) from None
    channels = {
        name: np.ascontiguousarray(values[:, 1 + k * N_FINGERS : 1 + (k + 1) * N_FINGERS])
        for k, name in enumerate(RECORDING_CHANNELS)
    }
    recording = Recording(str(p), np.ascontiguousarray(values[:, 0]), channels)
    check_recording(recording)
    return recording


def _is_number(text: str) -> bool:
    try:
        _number(text)
    except ValueError:
        return False
    return True


def _longest_nan_run(mask: FloatArray) -> tuple[int, int]:
    """Length and start of the longest run of True in a 1-D boolean array."""
    if not mask.any():
        return 0, 0
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    starts, ends = edges[::2], edges[1::2]
    k = int(np.argmax(ends - starts))
    return int(ends[k] - starts[k]), int(starts[k])


def check_recording(rec: Recording) -> None:
    """Raise :class:`RecordingError` unless ``rec`` can be replayed and fitted.

    Needs: ``t_s`` finite and increasing, evenly sampled at 50-1000 Hz with no gap longer
    than three intervals; at least 60 s; every command present; no reading missing for
    longer than 0.1 s; chambers vented at the start (a replay starts from rest).
    """
    src = rec.source
    t = rec.t_s
    if t.shape[0] < 3 or not np.all(np.isfinite(t)):
        bad = "fewer than 3 samples" if t.shape[0] < 3 else "an empty or non-finite t_s"
        raise RecordingError(
            f"{src}: {bad}; the fit needs at least {MIN_DURATION_S:g} s of samples"
        )
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise RecordingError(f"{src}: t_s does not increase at t = {t[k + 1]:g} s (line {k + 3})")
    median = float(np.median(dt))
    rate = 1.0 / median
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise RecordingError(
            f"{src}: sampled at {rate:.3g} Hz; the fit needs {MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz"
        )
    if dt.max() > max(MAX_INTERVAL_RATIO * median, MAX_GAP_S):
        k = int(np.argmax(dt))
        raise RecordingError(
            f"{src}: a gap of {dt[k]:.3g} s at t = {t[k]:g} s; the fit needs a sample every "
            f"{median:.3g} s (at most {max(MAX_INTERVAL_RATIO * median, MAX_GAP_S):.3g} s apart)"
        )
    duration = float(t[-1] - t[0])
    if duration < MIN_DURATION_S:
        raise RecordingError(
            f"{src}: {duration:.3g} s of samples; the fit needs at least {MIN_DURATION_S:g} s "
            "(the identification protocol records 272 s)"
        )
    for name in ("command_a_kpa", "command_b_kpa"):
        nan = ~np.isfinite(rec.channels[name])
        if nan.any():
            k, i = (int(v[0]) for v in np.nonzero(nan))
            raise RecordingError(
                f"{src}: column {FINGERS[i]}_{name} is empty at t = {t[k]:g} s; "
                "the replay needs every command"
            )
    longest = round(MAX_GAP_S / median)
    for name in ("measured_rad", "pressure_a_kpa", "pressure_b_kpa"):
        values = rec.channels[name]
        for i in range(N_FINGERS):
            run, start = _longest_nan_run(~np.isfinite(values[:, i]))
            if run > longest:
                raise RecordingError(
                    f"{src}: column {FINGERS[i]}_{name} is empty for {run * median:.3g} s from "
                    f"t = {t[start]:g} s; the fit bridges gaps of at most {MAX_GAP_S:g} s"
                )
    opening = t < t[0] + VENTED_WINDOW_S
    for name in ("pressure_a_kpa", "pressure_b_kpa"):
        first = np.nanmedian(rec.channels[name][opening], axis=0)
        if np.any(first > VENTED_AT_START_KPA):
            i = int(np.nanargmax(first))
            raise RecordingError(
                f"{src}: column {FINGERS[i]}_{name} reads {first[i]:.3g} kPa (median) over "
                f"its first {VENTED_WINDOW_S:g} s; a recording must start vented (below "
                f"{VENTED_AT_START_KPA:g} kPa), as a session does"
            )


def check_excitation(recordings: Sequence[Recording]) -> None:
    """Raise :class:`RecordingError` for a finger whose chambers the recordings never drove."""
    for i, finger in enumerate(FINGERS):
        for name, need in (
            ("command_a_kpa", MIN_EXCITATION_A_KPA),
            ("command_b_kpa", MIN_EXCITATION_B_KPA),
        ):
            top = max(float(r.channels[name][:, i].max()) for r in recordings)
            if top < need:
                files = ", ".join(r.source for r in recordings)
                raise RecordingError(
                    f"finger {finger}: column {finger}_{name} reaches only {top:.3g} kPa in "
                    f"{files}; the fit needs steps of at least {need:g} kPa on each chamber "
                    "(record the identification protocol: pamdash bench identify, or an "
                    "identification session)"
                )


# -- the fit ---------------------------------------------------------------------------------

PRESSURE_FIELDS: tuple[str, ...] = (
    "valve_time_constant_s",
    "fill_time_constant_s",
    "vent_time_constant_s",
    "valve_deadband_kpa",
    "max_fill_rate_kpa_s",
    "max_vent_rate_kpa_s",
)
"""Fitted from command to measured chamber pressure."""
MECHANICS_FIELDS: tuple[str, ...] = (
    "finger_flexion_stiffness_n_m_rad",
    "finger_extension_stiffness_n_m_rad",
    "finger_damping_n_m_s_rad",
    "hysteresis_torque_n_m",
    "hysteresis_width_rad",
)
"""Fitted from measured chamber pressure to measured angle."""
NOISE_FIELDS: tuple[str, ...] = (
    "sensor_noise_rad",
    "pressure_ripple_kpa",
    "pressure_ripple_time_constant_s",
)
"""Estimated from the residuals of the two fits."""

FIXED_REASONS: dict[str, str] = {
    "pressure_gain": "scaling every torque together leaves the motion unchanged (the "
    "inertia is too small to tell): kept, so the stiffnesses are in its units",
    "stiffness_scale": "the PAM's own stiffness and the finger's are both linear in the "
    "angle; only the small cubic term tells them apart",
    "extension_gain": "chamber B's moment is told from the finger's extension stiffness "
    "only by the extension time constant",
    "finger_inertia_kg_m2": "its time constant (J/c, about 1 ms) is far below the 100 Hz sampling",
    "damping_n_m_s_rad": "the PAM's damping adds to the finger's, which is fitted",
    "spastic_gain_n_m_s_rad": "acts only in fast extension, which the protocol does not drive",
}
"""Candidates the fit keeps from the base plant, and why (the report measures how much of
each one's effect the fitted parameters already explain)."""

MAX_RELATIVE_SE = 0.2
"""A fitted parameter whose standard error exceeds this fraction of its value is reported
as not determined by the data and kept at the base plant's value."""
HOLDOUT_FRACTION = 0.25

FROZEN_INERTIA_KG_M2 = 1e6
"""The finger's inertia in the pressure path's replay: it holds the finger still."""

_FIELD_INDEX = {
    "valve_time_constant_s": TAU_VALVE,
    "fill_time_constant_s": TAU_FILL,
    "vent_time_constant_s": TAU_VENT,
    "max_fill_rate_kpa_s": RATE_FILL,
    "max_vent_rate_kpa_s": RATE_VENT,
    "hysteresis_torque_n_m": HYST_TORQUE,
    "hysteresis_width_rad": HYST_WIDTH,
    "finger_flexion_stiffness_n_m_rad": K_FLEX,
    "finger_extension_stiffness_n_m_rad": K_EXT,
    "finger_damping_n_m_s_rad": FINGER_DAMPING,
    "valve_deadband_kpa": VALVE_DEADBAND,
}
"""Where each fitted field sits in the kernels' packed parameter row."""


@dataclass(frozen=True)
class ParameterEstimate:
    """One parameter of one finger: the value written, and how well the data set it."""

    value: float
    relative_se: float
    """Standard error over value (inf: the data carry no information on it)."""
    determined: bool
    fitted_to: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "value": self.value,
            "relative_se": self.relative_se if math.isfinite(self.relative_se) else None,
            "determined": self.determined,
            "fitted_to": self.fitted_to,
        }


@dataclass(frozen=True)
class FingerFit:
    """One finger's fit and its quality on the held-back data."""

    parameters: dict[str, ParameterEstimate]
    fixed_unique_fraction: dict[str, float]
    """For each kept candidate, the fraction of its effect on the angle that the fitted
    parameters cannot reproduce (0: indistinguishable from them; 1: independent)."""
    holdout_angle_rms_rad: float
    holdout_angle_from_pressure_rms_rad: float
    holdout_pressure_rms_kpa: float
    fit_angle_rms_rad: float
    fit_pressure_rms_kpa: float

    @property
    def undetermined(self) -> list[str]:
        return [n for n, p in self.parameters.items() if not p.determined]

    def as_dict(self) -> dict[str, Any]:
        return {
            "holdout_angle_rms_rad": self.holdout_angle_rms_rad,
            "holdout_angle_from_pressure_rms_rad": self.holdout_angle_from_pressure_rms_rad,
            "holdout_pressure_rms_kpa": self.holdout_pressure_rms_kpa,
            "fit_angle_rms_rad": self.fit_angle_rms_rad,
            "fit_pressure_rms_kpa": self.fit_pressure_rms_kpa,
            "parameters": {n: p.as_dict() for n, p in self.parameters.items()},
            "undetermined": self.undetermined,
            "kept_from_base": {
                n: {"unique_fraction": u, "reason": FIXED_REASONS[n]}
                for n, u in self.fixed_unique_fraction.items()
            },
        }


@dataclass(frozen=True)
class TwinFit:
    """The fitted plant and each finger's report."""

    plant: PlantConfig
    base: PlantConfig
    fingers: dict[str, FingerFit]
    sources: tuple[str, ...]
    holdout_fraction: float
    wall_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "sources": list(self.sources),
            "base": self.base.source,
            "holdout_fraction": self.holdout_fraction,
            "wall_s": self.wall_s,
            "fingers": {n: f.as_dict() for n, f in self.fingers.items()},
        }


@dataclass
class _Data:
    """One finger's samples across recordings, and where the fit and hold-back parts are."""

    t: list[FloatArray]
    cmd_a: list[FloatArray]
    cmd_b: list[FloatArray]
    angle: list[FloatArray]
    pa: list[FloatArray]
    pb: list[FloatArray]
    split: list[int]
    pa_filled: list[FloatArray] = field(default_factory=list)
    pb_filled: list[FloatArray] = field(default_factory=list)

    def part(self, values: list[FloatArray], fit: bool) -> FloatArray:
        return np.concatenate(
            [v[:s] if fit else v[s:] for v, s in zip(values, self.split, strict=True)]
        )


def _bridge(values: FloatArray) -> FloatArray:
    """Short NaN gaps filled linearly (the replay's pressure input needs every sample)."""
    ok = np.isfinite(values)
    if ok.all():
        return np.ascontiguousarray(values)
    idx = np.arange(values.shape[0])
    return np.interp(idx, idx[ok], values[ok])


def _finger_data(recordings: Sequence[Recording], i: int, holdout: float) -> _Data:
    ch = [r.channels for r in recordings]
    d = _Data(
        t=[np.ascontiguousarray(r.t_s - r.t_s[0]) for r in recordings],
        cmd_a=[np.ascontiguousarray(c["command_a_kpa"][:, i : i + 1]) for c in ch],
        cmd_b=[np.ascontiguousarray(c["command_b_kpa"][:, i : i + 1]) for c in ch],
        angle=[c["measured_rad"][:, i] for c in ch],
        pa=[c["pressure_a_kpa"][:, i] for c in ch],
        pb=[c["pressure_b_kpa"][:, i] for c in ch],
        split=[round((1.0 - holdout) * r.t_s.shape[0]) for r in recordings],
    )
    d.pa_filled = [_bridge(v)[:, None].copy() for v in d.pa]
    d.pb_filled = [_bridge(v)[:, None].copy() for v in d.pb]
    return d


class _Replay:
    """One finger's kernel parameters, with a subset of fields set from a scaled vector."""

    def __init__(
        self, row: FloatArray, fields: Sequence[str], reference: FloatArray, substeps: int
    ) -> None:
        self.row = row.copy()
        self.fields = list(fields)
        self.reference = reference
        self.substeps = substeps

    def params(self, x: FloatArray) -> FloatArray:
        p = self.row.copy()[None, :]
        for j, name in enumerate(self.fields):
            p[0, _FIELD_INDEX[name]] = x[j] * self.reference[j]
        p[:, FASTEST_RATE] = fastest_rate(p)  # the kernels size their sub-steps by it
        return p

    def pressures(
        self, x: FloatArray, d: _Data, fit: bool
    ) -> tuple[list[FloatArray], list[FloatArray]]:
        """Replayed chamber pressures of each recording, A and B (the fit part, or all)."""
        p = self.params(x)
        out_a: list[FloatArray] = []
        out_b: list[FloatArray] = []
        for t, ca, cb, s in zip(d.t, d.cmd_a, d.cmd_b, d.split, strict=True):
            n = s if fit else t.shape[0]
            theta = np.empty((n, 1))
            press = np.empty((n, 1, 2))
            replay_commands(p, t[:n], ca[:n], cb[:n], self.substeps, theta, press)
            out_a.append(press[:, 0, 0])
            out_b.append(press[:, 0, 1])
        return out_a, out_b

    def angles_from_pressure(self, x: FloatArray, d: _Data, fit: bool) -> list[FloatArray]:
        p = self.params(x)
        out = []
        for t, pa, pb, s in zip(d.t, d.pa_filled, d.pb_filled, d.split, strict=True):
            n = s if fit else t.shape[0]
            theta = np.empty((n, 1))
            replay_pressures(p, t[:n], pa[:n], pb[:n], self.substeps, theta)
            out.append(theta[:, 0])
        return out

    def angles_from_commands(self, x: FloatArray, d: _Data) -> list[FloatArray]:
        p = self.params(x)
        out = []
        for t, ca, cb in zip(d.t, d.cmd_a, d.cmd_b, strict=True):
            theta = np.empty((t.shape[0], 1))
            press = np.empty((t.shape[0], 1, 2))
            replay_commands(p, t, ca, cb, self.substeps, theta, press)
            out.append(theta[:, 0])
        return out


def _residual(
    simulated: list[FloatArray], measured: list[FloatArray], d: _Data, fit: bool
) -> FloatArray:
    sim = np.concatenate(simulated) if fit else d.part(simulated, fit=False)
    meas = d.part(measured, fit=fit)
    r = sim - meas
    return np.where(np.isfinite(r), r, 0.0)


def _sensor_mean(chamber_kpa: list[FloatArray], ripple_kpa: float) -> list[FloatArray]:
    """What a pressure sensor reads on average, per recording, on a chamber at
    ``chamber_kpa`` under a Gaussian ripple of standard deviation σ = ``ripple_kpa`` that
    it clips at 0: E[max(p + r, 0)] = p·Φ(p/σ) + σ·φ(p/σ).

    A vented chamber reads σ/√(2π) on average (0.8 kPa at the rig's 2 kPa), not 0: fitted
    against 0, the vents and the low pressures pull the time constants off. With this and
    :func:`_whiten`, the valve's mean error over twins the fit was not told about went from
    −7.7 % to −2.0 % (docs/plant.md).
    """
    if ripple_kpa <= 0.0:
        return [np.maximum(p, 0.0) for p in chamber_kpa]
    out = []
    for p in chamber_kpa:
        z = p / ripple_kpa
        out.append(p * ndtr(z) + ripple_kpa * np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))
    return out


def _whiten(residual: FloatArray, lengths: Sequence[int], rho: float) -> FloatArray:
    """``residual[k] − ρ·residual[k−1]`` within each recording (``lengths`` samples each).

    The ripple is an Ornstein–Uhlenbeck process, so AR(1) at a fixed sampling interval with
    ρ = exp(−dt/τ_r): prewhitened, least squares weighs each sample as the ripple's
    likelihood does (generalised least squares) instead of the ripple's slow swings.
    """
    pieces = np.split(residual, np.cumsum(lengths)[:-1])
    return np.concatenate([q[1:] - rho * q[:-1] for q in pieces])


def _rms(r: FloatArray) -> float:
    return float(np.sqrt(np.mean(r * r))) if r.size else math.nan


def _lag1(r: FloatArray) -> float:
    r = r - r.mean()
    den = float(np.dot(r, r))
    return float(np.dot(r[1:], r[:-1]) / den) if den > 0 else 0.0


def _relative_se(jac: FloatArray, residual: FloatArray, x: FloatArray) -> FloatArray:
    """Standard error of each scaled parameter over its value.

    s²·(JᵀJ)⁻¹ through the SVD (a direction the data do not see has an infinite
    error), with s² inflated for residuals correlated in time (AR(1): the effective
    number of samples is n·(1 - ρ)/(1 + ρ)).
    """
    m, n = jac.shape
    rho = min(max(_lag1(residual), 0.0), 0.999)
    s2 = float(residual @ residual) / max(m - n, 1) * (1.0 + rho) / (1.0 - rho)
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    tiny = sv <= max(sv.max(initial=0.0), 1e-300) * 1e-8
    inv = np.where(tiny, 0.0, 1.0 / np.where(tiny, 1.0, sv) ** 2)
    var = (vt.T**2 * inv) @ np.ones(n) * s2
    blind = (np.abs(vt.T[:, tiny]) > 1e-6).any(axis=1) if tiny.any() else np.zeros(n, bool)
    se = np.sqrt(var)
    se[blind] = np.inf
    return np.asarray(se / np.maximum(np.abs(x), 1e-12))


def _bounds(fields: Sequence[str], start: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Scaled bounds: within the field's allowed range and a factor 20 of the start."""
    lo, hi = [], []
    for name, ref in zip(fields, start, strict=True):
        meta = FingerPlantConfig.model_fields[name].metadata
        field_lo = next((float(m.ge) for m in meta if getattr(m, "ge", None) is not None), 0.0)
        field_hi = next(float(m.le) for m in meta if getattr(m, "le", None) is not None)
        lo.append(max(field_lo, ref / 20.0) / ref)
        hi.append(min(field_hi, ref * 20.0) / ref)
    return np.array(lo), np.array(hi)


def _reference(fields: Sequence[str], base: FingerPlantConfig) -> FloatArray:
    """The base's values, as the unit of each scaled parameter (a floor keeps zeros out)."""
    floor = {
        "valve_deadband_kpa": 0.5,
        "hysteresis_torque_n_m": 5e-4,
        "finger_flexion_stiffness_n_m_rad": 1e-3,
    }
    return np.array([max(float(getattr(base, n)), floor.get(n, 1e-9)) for n in fields])


def _least_squares(
    fun: Callable[[FloatArray], FloatArray], x0: FloatArray, bounds: tuple[FloatArray, FloatArray]
) -> Any:
    x0 = np.clip(x0, bounds[0] + 1e-9, bounds[1] - 1e-9)
    return least_squares(
        fun, x0, bounds=bounds, x_scale=1.0, diff_step=1e-3, xtol=1e-4, ftol=1e-6, max_nfev=60
    )


@dataclass(frozen=True)
class _StageResult:
    fields: list[str]
    x: FloatArray
    """Scaled values of every field (1.0, the start, for those not determined)."""
    relative_se: FloatArray
    determined: FloatArray
    jac: FloatArray
    """Jacobian of the last pass, over the fields it left free."""


Residual = Callable[["_Replay", FloatArray], FloatArray]


def _fit_stage(
    row: FloatArray,
    fields: Sequence[str],
    cfg: FingerPlantConfig,
    substeps: int,
    residual: Residual,
) -> _StageResult:
    """Fit ``fields``; refit once without those the data did not determine."""
    free = list(fields)
    reference = _reference(fields, cfg)
    x_all = np.ones(len(fields))
    rse_all = np.full(len(fields), np.inf)
    determined = np.zeros(len(fields), dtype=bool)
    for attempt in range(2):
        cols = [fields.index(n) for n in free]
        replay = _Replay(row, free, reference[cols], substeps)
        bounds = _bounds(free, reference[cols])
        res = _least_squares(partial(residual, replay), x_all[cols], bounds)
        rse = _relative_se(res.jac, res.fun, res.x)
        ok = (rse <= MAX_RELATIVE_SE) & (res.active_mask == 0)
        x_all[cols] = res.x
        rse_all[cols] = rse
        determined[cols] = ok
        # Once more without the undetermined, unless the data were blind to all of them
        # (their sensitivity is nil, so they did not move the others).
        if attempt == 1 or ok.all() or not ok.any() or np.all(np.isinf(rse[~ok])):
            break
        free = [n for n, good in zip(free, ok, strict=True) if good]
    x_all[~determined] = 1.0
    return _StageResult(list(fields), x_all, rse_all, determined, res.jac)


def _apply(row: FloatArray, stage: _StageResult, cfg: FingerPlantConfig) -> FloatArray:
    """``row`` with the stage's determined values in place."""
    out = row.copy()
    for name, xv, rv, ok in zip(
        stage.fields, stage.x, _reference(stage.fields, cfg), stage.determined, strict=True
    ):
        if ok:
            out[_FIELD_INDEX[name]] = xv * rv
    return out


def _fit_finger(
    i: int,
    recordings: Sequence[Recording],
    base: PlantConfig,
    holdout: float,
) -> tuple[FingerPlantConfig, FingerFit]:
    cfg = base.fingers[i]
    d = _finger_data(recordings, i, holdout)
    dt = max(float(np.median(np.diff(t))) for t in d.t)
    row = pack_parameters(base)[i]
    none = np.zeros(0)

    # The pressure residual as the sensor sees the ripple (the base's): against its mean
    # reading, clipped at 0, and prewhitened, the ripple being correlated in time.
    rho = math.exp(-dt / cfg.pressure_ripple_time_constant_s)

    def pressure_residual(rp: _Replay, x: FloatArray) -> FloatArray:
        sim_a, sim_b = rp.pressures(x, d, fit=True)
        return np.concatenate(
            [
                _whiten(
                    _residual(_sensor_mean(sim, cfg.pressure_ripple_kpa), meas, d, True),
                    d.split,
                    rho,
                )
                for sim, meas in ((sim_a, d.pa), (sim_b, d.pb))
            ]
        )

    def angle_residual(rp: _Replay, x: FloatArray) -> FloatArray:
        return _residual(rp.angles_from_pressure(x, d, fit=True), d.angle, d, True)

    # The pressure path does not depend on the mechanics: its replay holds the finger still
    # (a huge inertia, so the stiff finger mode cannot limit the step) and takes sub-steps
    # of a quarter of the shortest pressure time constant.
    still = row.copy()
    still[FINGER_INERTIA] = FROZEN_INERTIA_KG_M2
    tau = min(cfg.valve_time_constant_s, cfg.fill_time_constant_s, cfg.vent_time_constant_s)
    press = _fit_stage(still, PRESSURE_FIELDS, cfg, math.ceil(4.0 * dt / tau), pressure_residual)
    row = _apply(row, press, cfg)
    # The mechanics' replay takes the base's sub-steps, more where the finger is stiff.
    steps = base.rig.substeps
    mech = _fit_stage(row, MECHANICS_FIELDS, cfg, steps, angle_residual)
    row = _apply(row, mech, cfg)
    final = _Replay(row, [], none, steps)
    # Noise: what the deterministic replay leaves.
    r_angle = angle_residual(final, none)
    quantum = cfg.sensor_resolution_rad
    sensor_noise = math.sqrt(max(float(np.var(r_angle)) - quantum**2 / 12.0, 0.0))
    sim_a, sim_b = final.pressures(none, d, fit=True)
    r_press = []
    for sim, meas in ((sim_a, d.pa), (sim_b, d.pb)):
        s, m = np.concatenate(sim), d.part(meas, fit=True)
        r = (s - m)[s > VENTED_AT_START_KPA]  # a vented chamber reads its ripple clipped at 0
        r_press.append(r[np.isfinite(r)])
    r_p = np.concatenate(r_press)
    ripple = float(np.std(r_p))
    rho = min(max(_lag1(r_p), 1e-3), 0.999)
    # The prediction on held-back data: the whole twin from the commands.
    hold_angle = _residual(final.angles_from_commands(none, d), d.angle, d, fit=False)
    hold_a, hold_b = final.pressures(none, d, fit=False)
    hold_press = np.concatenate(
        [_residual(hold_a, d.pa, d, False), _residual(hold_b, d.pb, d, False)]
    )
    hold_mech = _residual(final.angles_from_pressure(none, d, fit=False), d.angle, d, fit=False)
    params: dict[str, ParameterEstimate] = {}
    for stage, what in (
        (press, "command -> measured chamber pressure"),
        (mech, "measured chamber pressure -> measured angle"),
    ):
        ref = _reference(stage.fields, cfg)
        for name, xv, rse, ok, rv in zip(
            stage.fields, stage.x, stage.relative_se, stage.determined, ref, strict=True
        ):
            value = float(xv * rv) if ok else float(getattr(cfg, name))
            params[name] = ParameterEstimate(value, float(rse), bool(ok), what)
    noise = {
        "sensor_noise_rad": (sensor_noise, "angle residual of the mechanics fit"),
        "pressure_ripple_kpa": (ripple, "pressure residual of the pressure-path fit"),
        "pressure_ripple_time_constant_s": (
            -dt / math.log(rho),
            "lag-1 autocorrelation of that residual",
        ),
    }
    for name, (value, what) in noise.items():
        params[name] = ParameterEstimate(_clip_to_field(name, value), math.nan, True, what)
    fitted = FingerPlantConfig.model_validate(
        {**cfg.model_dump(), **{n: p.value for n, p in params.items()}}
    )
    report = FingerFit(
        parameters=params,
        fixed_unique_fraction=_unique_fractions(final, mech, base, i, angle_residual),
        holdout_angle_rms_rad=_rms(hold_angle),
        holdout_angle_from_pressure_rms_rad=_rms(hold_mech),
        holdout_pressure_rms_kpa=_rms(hold_press),
        fit_angle_rms_rad=_rms(r_angle),
        fit_pressure_rms_kpa=_rms(r_p),
    )
    return fitted, report


def fit_twin(
    recordings: Sequence[Recording],
    base: PlantConfig | None = None,
    holdout_fraction: float = HOLDOUT_FRACTION,
    progress: Callable[[str], object] | None = None,
    workers: int | None = None,
) -> TwinFit:
    """Fit the twin's identifiable parameters to recordings of one glove on one patient.

    Each recording is replayed from rest (a session starts vented, the finger straight);
    the last ``holdout_fraction`` of each is held back and only predicted. Fingers are
    independent problems, fitted on ``workers`` threads (default: one per finger; the
    replay kernels release the GIL, so they share the CPUs evenly). ``progress`` is called
    with the finger's name as each finger is done.

    Raises:
        RecordingError: if a recording cannot be used, or a finger's chambers were never driven.
    """
    start = time.perf_counter()
    require_finite_in_range("holdout_fraction", holdout_fraction, 0.05, 0.5)
    for rec in recordings:
        check_recording(rec)
    check_excitation(recordings)
    base = base or PlantConfig.paper_twin()
    n_workers = workers or N_FINGERS

    def one(i: int) -> tuple[FingerPlantConfig, FingerFit]:
        out = _fit_finger(i, recordings, base, holdout_fraction)
        if progress:
            progress(FINGERS[i])
        return out

    with ThreadPoolExecutor(max_workers=n_workers) as pool:
        results = list(pool.map(one, range(N_FINGERS)))
    plant = PlantConfig(base.rig, tuple(r[0] for r in results), "fitted")
    reports = {name: r[1] for name, r in zip(FINGERS, results, strict=True)}
    return TwinFit(
        plant,
        base,
        reports,
        tuple(r.source for r in recordings),
        holdout_fraction,
        time.perf_counter() - start,
    )


def _clip_to_field(name: str, value: float) -> float:
    meta = FingerPlantConfig.model_fields[name].metadata
    lo = next((float(m.ge) for m in meta if getattr(m, "ge", None) is not None), None)
    glo = next((float(m.gt) for m in meta if getattr(m, "gt", None) is not None), None)
    hi = next(float(m.le) for m in meta if getattr(m, "le", None) is not None)
    low = lo if lo is not None else (glo if glo is not None else 0.0) * (1 + 1e-9) + 1e-12
    return float(min(max(value, low), hi))


def _unique_fractions(
    final: _Replay, mech: _StageResult, base: PlantConfig, i: int, angle_residual: Residual
) -> dict[str, float]:
    """For each kept candidate, the part of its effect on the angle (a 1 % change) that a
    combination of the fitted mechanics parameters cannot reproduce, as a fraction."""
    none = np.zeros(0)
    r0 = angle_residual(final, none)
    packed = pack_parameters(base)[i]
    out: dict[str, float] = {}
    for name in FIXED_REASONS:
        value = float(getattr(base.fingers[i], name))
        bumped = base.fingers[i].model_copy(update={name: value * 1.01 if value else 1e-6})
        fingers = tuple(bumped if k == i else f for k, f in enumerate(base.fingers))
        delta = pack_parameters(PlantConfig(base.rig, fingers))[i] - packed
        col = angle_residual(_Replay(final.row + delta, [], none, final.substeps), none) - r0
        norm = float(np.linalg.norm(col))
        if norm == 0.0:
            out[name] = 0.0
            continue
        coef, *_ = np.linalg.lstsq(mech.jac, col, rcond=None)
        out[name] = float(np.linalg.norm(col - mech.jac @ coef) / norm)
    return out


# -- writing the fitted plant ----------------------------------------------------------------


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(f"{value:.6g}"))  # six digits: far below any fit's standard error


def plant_toml(
    plant: PlantConfig,
    header: Sequence[str] = (),
    notes: dict[tuple[str, str], str] | None = None,
) -> str:
    """``plant`` as a plant TOML file (:meth:`PlantConfig.load` reads it), six digits a number.

    ``[finger_defaults]`` holds the index finger's fields, each ``[finger.<name>]`` what
    differs from them. ``notes[(finger, field)]`` is written as that line's comment.
    """
    notes = notes or {}
    lines = [f"# {h}" for h in header]
    lines += ["", "[rig]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in plant.rig.model_dump().items()]
    ref_name = "index"
    ref = plant.fingers[FINGERS.index(ref_name)].model_dump()

    def entry(finger: str, name: str, value: Any) -> str:
        note = notes.get((finger, name))
        return f"{name} = {_toml_value(value)}" + (f"  # {note}" if note else "")

    lines += ["", f"[finger_defaults]  # the {ref_name} finger's values"]
    lines += [entry(ref_name, k, ref[k]) for k in FINGER_FIELDS]
    for name, finger in zip(FINGERS, plant.fingers, strict=True):
        if name == ref_name:
            continue
        values = finger.model_dump()
        lines += ["", f"[finger.{name}]"]
        lines += [entry(name, k, values[k]) for k in FINGER_FIELDS if values[k] != ref[k]]
    return "\n".join(lines) + "\n"


def fit_notes(fit: TwinFit) -> dict[tuple[str, str], str]:
    """Per finger and field, what the fit did with it: the comments of :func:`plant_toml`."""
    notes: dict[tuple[str, str], str] = {}
    for finger, report in fit.fingers.items():
        for name, est in report.parameters.items():
            if name in NOISE_FIELDS:
                notes[(finger, name)] = f"estimated from the {est.fitted_to}"
            elif est.determined:
                notes[(finger, name)] = (
                    f"fitted to {est.fitted_to} (standard error {100 * est.relative_se:.2g} %)"
                )
            else:
                se = (
                    "no information"
                    if not math.isfinite(est.relative_se)
                    else (f"standard error {100 * est.relative_se:.2g} %")
                )
                notes[(finger, name)] = (
                    f"not determined by the recordings ({se}): kept from the base"
                )
        for name in FIXED_REASONS:
            notes[(finger, name)] = "kept from the base"
    return notes

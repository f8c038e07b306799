"""Stored therapy history for the report tests and benchmark, through the storage API.

Each synthetic session is what the recorder would have stored of a real one: samples of
the passive trajectory at 100 Hz as :class:`hardware.loop.LoopSample`, fed to a
:class:`~backend.storage.recorder.SampleRecorder` (compressed chunks, one a second),
ended by :func:`~backend.storage.recorder.finish_run` (statistics from what was stored);
then its times are moved to the day it is meant to have happened. The measured angle
follows the desired one with a lag, reaches ``reach`` of the peak (a stiff hand), and has
sensor noise, so statistics and plots look like the real thing.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta

import numpy as np
from sqlalchemy import Engine
from sqlalchemy.orm import Session

from backend.storage.models import Booking, SafetyEventRecord, SessionRun
from backend.storage.recorder import SampleRecorder, finish_run, start_run
from hardware.loop import LoopSample
from pamcore.parameters import FINGERS
from pamcore.trajectories import PassiveTrajectory

DT_S = 0.01


@dataclass(frozen=True)
class SyntheticSession:
    started_at: datetime
    duration_s: float = 16.0
    peak_rad: float = 1.0
    period_s: float = 8.0
    reach: float = 0.85
    """Fraction of the desired angle the finger reaches."""
    status: str = "completed"
    fingers: Sequence[str] = FINGERS
    seed: int = 0
    booked: bool = True
    dropout_s: tuple[float, float] | None = None
    """A stretch (from, to) s where the ring finger's sensor gave no reading (NaN)."""


def synthetic_samples(spec: SyntheticSession, first_sequence: int = 1) -> Iterator[LoopSample]:
    """The session's samples, one second's worth at a time in memory."""
    rng = np.random.default_rng(spec.seed)
    peaks = np.array([spec.peak_rad if f in spec.fingers else 0.0 for f in FINGERS])
    trajectory = PassiveTrajectory(peak_rad=peaks, period_s=spec.period_s)
    n = round(spec.duration_s / DT_S)
    per_finger_reach = spec.reach * (1.0 + 0.04 * np.arange(len(FINGERS)) - 0.08)
    for first in range(0, n, 100):
        t = np.arange(first, min(first + 100, n), dtype=np.float64) * DT_S
        desired, _, _ = trajectory.evaluate(t)
        lagged, _, _ = trajectory.evaluate(np.maximum(t - 0.15, 0.0))
        measured = lagged * per_finger_reach + rng.normal(0.0, 0.01, desired.shape)
        if spec.dropout_s is not None:
            gone = (t >= spec.dropout_s[0]) & (t < spec.dropout_s[1])
            measured[gone, FINGERS.index("ring")] = np.nan
        command_a = np.clip(150.0 * desired, 0.0, 180.0)
        command_b = np.clip(40.0 - 30.0 * desired, 0.0, 60.0)
        pressure = np.stack([0.95 * command_a, 0.95 * command_b], axis=2)
        for i in range(t.shape[0]):
            yield LoopSample(
                sequence=first_sequence + first + i,
                t_s=float(t[i]),
                desired_rad=desired[i],
                measured_rad=measured[i],
                error_rad=desired[i] - measured[i],
                command_a_kpa=command_a[i],
                command_b_kpa=command_b[i],
                pressure_kpa=pressure[i],
                safety_state="ok",
                late_s=0.0,
                tracking=True,
            )


def store_session(
    engine: Engine,
    spec: SyntheticSession,
    patient_id: int,
    station_id: int,
    user_id: int,
    events: Sequence[tuple[str, str, bool]] = (),
) -> int:
    """Record ``spec`` as the recorder would, end it, date it; its run id. ``events``:
    (alarm, priority, latched) safety events, a second apart from the start."""
    booking_id = None
    if spec.booked:
        with Session(engine) as db, db.begin():
            booking = Booking(
                patient_id=patient_id,
                station_id=station_id,
                starts_at=spec.started_at,
                ends_at=spec.started_at + timedelta(minutes=30),
                mode="passive",
                parameters={
                    "mode": "passive",
                    "peak_rad": spec.peak_rad,
                    "period_s": spec.period_s,
                    "repetitions": 1,
                },
                status="started",
            )
            db.add(booking)
            db.flush()
            booking_id = booking.id
    repetitions = max(1, round(spec.duration_s / spec.period_s))
    settings = {
        "parameters": {
            "mode": "passive",
            "peak_rad": spec.peak_rad,
            "period_s": spec.period_s,
            "repetitions": repetitions,
            "fingers": list(spec.fingers),
            "hold_peak_s": 0.0,
            "hold_rest_s": 0.0,
        },
        "controller": {"name": "rbfnno", "nodes": 10, "seed": 0},
    }
    run_id = start_run(
        engine,
        "passive",
        "rbfnno",
        patient_id=patient_id,
        station_id=station_id,
        booking_id=booking_id,
        started_by_id=user_id,
        settings=settings,
    )
    recorder = SampleRecorder(engine, run_id)
    batch: list[LoopSample] = []
    for sample in synthetic_samples(spec):
        batch.append(sample)
        if len(batch) == 10:  # as the runner's pump hands them over
            recorder.add(batch)
            batch = []
    recorder.add(batch)
    recorder.flush()
    with Session(engine) as db, db.begin():
        for k, (alarm, priority, latched) in enumerate(events):
            db.add(
                SafetyEventRecord(
                    run_id=run_id,
                    alarm=alarm,
                    priority=priority,
                    message=f"{alarm} on the index finger",
                    finger="index",
                    latched=latched,
                    at=spec.started_at + timedelta(seconds=k + 1),
                )
            )
    reason = "stopped by T Own: patient tired" if spec.status == "aborted" else ""
    finish_run(engine, run_id, spec.status, reason)
    with Session(engine) as db, db.begin():
        run = db.get_one(SessionRun, run_id)
        run.started_at = spec.started_at
        run.ended_at = spec.started_at + timedelta(seconds=spec.duration_s + 2.0)
    return run_id

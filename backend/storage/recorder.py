"""Record a running session's samples: a compressed chunk committed at least once a second.

A crash loses at most the last second. The recorder is a subscriber of the
control loop's samples (``hardware.broadcast``); it runs outside the loop and
never slows it: if it falls behind, its queue drops the oldest samples, and
the sequence numbers in the stored chunks show the gap.
"""

from __future__ import annotations

import itertools
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy import Engine, or_, select
from sqlalchemy.orm import Session

from backend.storage.codec import SampleBlock, decode, encode, join_blocks
from backend.storage.models import FingerStatistic, SampleChunk, SessionRun
from hardware.loop import LoopSample
from pamcore.parameters import FINGERS

FLUSH_EVERY_S = 1.0


def _columns(samples: list[LoopSample]) -> SampleBlock:
    def stack(get: str, col: int | None = None) -> np.ndarray:
        rows = [getattr(s, get) if col is None else getattr(s, get)[:, col] for s in samples]
        return np.asarray(np.stack(rows), dtype=np.float64)

    channels = {
        "desired_rad": stack("desired_rad"),
        "measured_rad": stack("measured_rad"),
        "command_a_kpa": stack("command_a_kpa"),
        "command_b_kpa": stack("command_b_kpa"),
        "pressure_a_kpa": stack("pressure_kpa", 0),
        "pressure_b_kpa": stack("pressure_kpa", 1),
    }
    return SampleBlock(
        np.array([s.t_s for s in samples], dtype=np.float64),
        channels,
        np.array([s.tracking for s in samples], dtype=bool),
    )


class SampleRecorder:
    """Buffers samples of one run and commits them as chunks."""

    def __init__(self, engine: Engine, run_id: int, flush_every_s: float = FLUSH_EVERY_S) -> None:
        self.engine = engine
        self.run_id = run_id
        self.flush_every_s = flush_every_s
        self._buffer: list[LoopSample] = []

    def extend(self, samples: list[LoopSample]) -> None:
        """Queue samples without committing."""
        self._buffer.extend(samples)

    def add(self, samples: list[LoopSample]) -> None:
        """Queue samples; commit a chunk once the buffer spans ``flush_every_s``.

        Raises:
            SQLAlchemyError: the commit failed; the samples stay buffered for the next try.
        """
        self._buffer.extend(samples)
        if self._buffer and self._buffer[-1].t_s - self._buffer[0].t_s >= self.flush_every_s:
            self.flush()

    def flush(self) -> None:
        """Commit what is buffered as one chunk (one transaction); on failure it stays."""
        if not self._buffer:
            return
        batch = self._buffer
        chunk = SampleChunk(
            run_id=self.run_id,
            first_sequence=batch[0].sequence,
            count=len(batch),
            t_first_s=batch[0].t_s,
            t_last_s=batch[-1].t_s,
            payload=encode(_columns(batch)),
        )
        with Session(self.engine) as session, session.begin():
            session.add(chunk)
        self._buffer = self._buffer[len(batch) :]


def start_run(engine: Engine, mode: str, controller: str, **fields: Any) -> int:
    """A new running session (``fields``: patient_id, station_id, settings, …); its id."""
    with Session(engine) as session, session.begin():
        run = SessionRun(
            mode=mode,
            controller=controller,
            status="running",
            started_at=datetime.now(UTC),
            **fields,
        )
        session.add(run)
        session.flush()
        return run.id


def load_samples(engine: Engine, run_id: int) -> SampleBlock:
    """Every stored sample of a run, in order."""
    with Session(engine) as session:
        chunks = session.scalars(
            select(SampleChunk)
            .where(SampleChunk.run_id == run_id)
            .order_by(SampleChunk.first_sequence)
        ).all()
        return join_blocks([decode(c.payload) for c in chunks])


def repetitions(desired_rad: np.ndarray, measured_rad: np.ndarray) -> np.ndarray:
    """Per finger, the flexions the finger really made (``(5,)`` ints; 0 for a finger at rest).

    The desired trajectory marks the cycles: one starts each time the desired angle
    rises through half its peak (after having been below a fifth of it, so a wobble at
    the threshold is not a new cycle). A cycle counts as a repetition when the measured
    angle, too, reached half the peak within it. So a repetition is never counted twice
    (a finger bouncing at the threshold) nor counted when the glove could not move the
    finger (paused, faulted, too weak).
    """
    n, fingers = measured_rad.shape
    counts = np.zeros(fingers, dtype=int)
    if n < 2:
        return counts
    # NaN (an open-loop protocol prescribes no angle) counts as rest: no cycles
    peak = np.abs(np.nan_to_num(desired_rad)).max(axis=0)
    for i in range(fingers):
        if not peak[i] > 0.05:
            continue
        starts = _rises(desired_rad[:, i], 0.5 * peak[i], 0.2 * peak[i])
        bounds = [*starts, n]
        m = np.nan_to_num(measured_rad[:, i], nan=-np.inf)
        counts[i] = sum(int(m[a:b].max() >= 0.5 * peak[i]) for a, b in itertools.pairwise(bounds))
    return counts


def _rises(x: np.ndarray, high: float, low: float) -> list[int]:
    """Indices where ``x`` rises to ``high`` or above after having been at ``low`` or below."""
    out = []
    armed = True
    for k, v in enumerate(x):
        if armed and v >= high:
            out.append(k)
            armed = False
        elif v <= low:
            armed = True
    return out


def tracked_statistics(block: SampleBlock) -> tuple[list[FingerStatistic], float]:
    """Per-finger statistics (Table 3's errors, reached flexion, repetitions) and the
    tracked time, s, over the samples where the glove was tracking (``block.tracked``).

    Start-up, pauses, a mirror source's pause, faults and vents are left out: there the
    desired angle stands still while the finger falls, and the error says nothing about
    tracking. Periods where a reading was missing (NaN) are left out too; a finger with
    no valid period gets empty statistics, not zeros.
    """
    tracked = block.tracked
    desired = block.channels["desired_rad"][tracked]
    measured = block.channels["measured_rad"][tracked]
    error = desired - measured
    reps = repetitions(desired, measured)
    period_s = float(np.median(np.diff(block.t_s))) if block.t_s.shape[0] >= 2 else 0.0
    out = []
    for i, name in enumerate(FINGERS):
        valid = np.isfinite(error[:, i])
        e = np.abs(error[valid, i])
        reached = measured[valid, i]
        out.append(
            FingerStatistic(
                finger=name,
                samples=int(valid.sum()),
                max_error_rad=float(e.max()) if e.size else None,
                mean_error_rad=float(e.mean()) if e.size else None,
                rmse_rad=float(np.sqrt(np.mean(e * e))) if e.size else None,
                reached_flexion_rad=float(reached.max()) if reached.size else None,
                repetitions=int(reps[i]),
            )
        )
    return out, float(tracked.sum()) * period_s


def finish_run(
    engine: Engine, run_id: int, status: str, reason: str = "", at_last_sample: bool = False
) -> None:
    """End a run with ``status`` (and why); its per-finger statistics and tracked time
    (``active_s``) from what was stored (:func:`tracked_statistics`).

    It ends now, or with ``at_last_sample`` (a run a crash cut short, swept on the next
    start) at its last stored sample: the downtime until the restart is no therapy.
    """
    block = load_samples(engine, run_id)
    statistics, active_s = tracked_statistics(block)
    with Session(engine) as session, session.begin():
        run = session.get_one(SessionRun, run_id)
        run.status = status
        run.ended_at = datetime.now(UTC)
        run.active_s = active_s
        if at_last_sample:  # a sample's t_s is the loop's time since the run started
            last_s = float(block.t_s[-1]) if block.t_s.size else 0.0
            run.ended_at = run.started_at + timedelta(seconds=last_s)
        if reason:
            run.end_reason = reason
        run.statistics.clear()
        session.flush()
        run.statistics.extend(statistics)


LIVE_STATUSES = ("running", "paused", "faulted")
NOT_STARTED = "not_started"
"""The status of a start that failed (the glove or the source did not start): an attempt
kept for the audit, never counted as a session."""


def abort_interrupted_runs(engine: Engine, server_id: str) -> list[int]:
    """On start-up: every run this server left live (running, paused, faulted) was cut
    short by its crash; mark it aborted, with statistics from the samples that reached
    the database. Other servers' runs on the same database are theirs to sweep; runs
    from before servers were named (``server_id`` unset) are swept by any."""
    with Session(engine) as session:
        ids = list(
            session.scalars(
                select(SessionRun.id)
                .where(SessionRun.status.in_(LIVE_STATUSES))
                .where(SessionRun.ended_at.is_(None))
                .where(or_(SessionRun.server_id == server_id, SessionRun.server_id.is_(None)))
                .order_by(SessionRun.id)
            )
        )
    for run_id in ids:
        finish_run(
            engine,
            run_id,
            "aborted",
            "the server stopped during the session "
            "(crash or power loss); statistics from the samples stored until then",
            at_last_sample=True,
        )
    return ids

"""Sample storage on a real SQLite file and the real PostgreSQL server.

The PostgreSQL run is required, not skipped: these machines run PostgreSQL at
127.0.0.1:5432 (trust authentication); each test session gets a database of
its own, dropped at the end.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sqlalchemy import Engine, inspect, text
from sqlalchemy.orm import Session

from backend.storage.codec import CHANNELS, CodecError, SampleBlock, decode, encode
from backend.storage.database import is_current, make_engine, upgrade
from backend.storage.models import Base, SessionRun
from backend.storage.recorder import (
    SampleRecorder,
    abort_interrupted_runs,
    finish_run,
    load_samples,
    repetitions,
    start_run,
)
from tests.hardware_helpers import make_rig


@pytest.fixture(params=["sqlite", "postgresql"])
def engine(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Engine]:
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'pamdash.db'}"
    else:
        url = request.getfixturevalue("postgres_url")
    upgrade(url)
    eng = make_engine(url)
    yield eng
    if eng.dialect.name == "postgresql":
        with eng.begin() as conn:
            conn.execute(
                text(
                    "TRUNCATE finger_statistic, sample_chunk, session_run RESTART IDENTITY CASCADE"
                )
            )
    eng.dispose()


def test_the_migrations_build_exactly_the_models_schema(engine: Engine) -> None:
    """Alembic's comparison of the migrated database with the ORM's models finds nothing
    to add, drop or change: a model changed without its migration fails here."""
    with engine.connect() as conn:
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []


def test_migrations_create_the_schema(engine: Engine) -> None:
    assert is_current(engine)
    tables = set(inspect(engine).get_table_names())
    assert {"session_run", "sample_chunk", "finger_statistic", "alembic_version"} <= tables
    if engine.dialect.name == "sqlite":
        with engine.connect() as conn:
            assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
            assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
            # FULL (2): a commit is on disk when it returns (issue 13, defect 14; the cost
            # is in docs/performance.md)
            assert conn.execute(text("PRAGMA synchronous")).scalar() == 2


def test_a_session_s_samples_round_trip_within_resolution(engine: Engine) -> None:
    rig = make_rig()
    sub = rig.loop.samples.subscribe(100_000)
    run_id = start_run(engine, "passive", "rbfnno-ff")
    recorder = SampleRecorder(engine, run_id)
    rig.loop.run(3.5)
    samples = sub.drain()
    for i in range(0, len(samples), 10):  # as a subscriber draining every 0.1 s would
        recorder.add(samples[i : i + 10])
    recorder.flush()
    stored = load_samples(engine, run_id)
    assert stored.t_s.shape[0] == len(samples) == 350
    measured = np.array([s.measured_rad for s in samples])
    np.testing.assert_allclose(stored.channels["measured_rad"], measured, atol=0.0005 + 1e-12)
    cmd_a = np.array([s.command_a_kpa for s in samples])
    np.testing.assert_allclose(stored.channels["command_a_kpa"], cmd_a, atol=0.05 + 1e-9)
    np.testing.assert_allclose(stored.t_s, [s.t_s for s in samples], atol=1e-6)
    with engine.connect() as conn:
        chunks = conn.execute(text("SELECT count(*) FROM sample_chunk")).scalar()
    assert chunks == 4  # flushed every second: at most a second is ever unsaved


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 300),
    data=st.data(),
)
def test_codec_round_trip_keeps_nan_and_resolution(n: int, data: st.DataObject) -> None:
    values = st.floats(-3.0, 3.0, allow_nan=False) | st.just(float("nan"))
    channels = {
        name: data.draw(arrays(np.float64, (n, 5), elements=values)) * (60 if "kpa" in name else 1)
        for name, _ in CHANNELS
    }
    t = np.cumsum(data.draw(arrays(np.float64, n, elements=st.floats(1e-4, 0.1))))
    block = SampleBlock(t, channels)
    back = decode(encode(block))
    np.testing.assert_allclose(back.t_s, t, atol=1e-6)
    for name, resolution in CHANNELS:
        want = channels[name]
        got = back.channels[name]
        assert np.array_equal(np.isnan(got), np.isnan(want))
        ok = ~np.isnan(want)
        assert np.all(np.abs(got[ok] - want[ok]) <= resolution / 2 + 1e-9)


def test_corrupt_chunks_are_refused() -> None:
    block = SampleBlock(np.arange(3.0), {name: np.zeros((3, 5)) for name, _ in CHANNELS})
    good = encode(block)
    body = 24  # a byte inside the compressed body, past the 20-byte header
    flipped = good[:body] + bytes([good[body] ^ 0xFF]) + good[body + 1 :]
    for bad in (b"", good[:8], b"XXXX" + good[4:], good[:-3], flipped):
        with pytest.raises(CodecError):
            decode(bad)


def test_an_interrupted_run_is_aborted_with_statistics_from_what_was_stored(
    engine: Engine,
) -> None:
    """What a restart after a crash does: the run that was running is aborted, and its
    statistics are those of the samples that reached the database."""
    rig = make_rig()
    sub = rig.loop.samples.subscribe(100_000)
    run_id = start_run(engine, "passive", "rbfnno-ff", server_id="station-pc-1")
    recorder = SampleRecorder(engine, run_id)
    rig.loop.run(2.5)
    samples = sub.drain()
    recorder.add(samples)  # 2.5 s spans more than a second: committed
    recorder.add([])  # then the process dies: nothing more is flushed
    other = start_run(engine, "passive", "pid")
    finish_run(engine, other, "completed")

    assert abort_interrupted_runs(engine, "station-pc-1") == [run_id]
    assert abort_interrupted_runs(engine, "station-pc-1") == []  # idempotent
    with Session(engine) as session:
        run = session.get_one(SessionRun, run_id)
        assert run.status == "aborted" and run.ended_at is not None
        stats = {s.finger: s for s in run.statistics}
        assert session.get_one(SessionRun, other).status == "completed"
    stored = load_samples(engine, run_id)
    error = np.abs(stored.channels["desired_rad"] - stored.channels["measured_rad"])
    assert set(stats) == {"thumb", "index", "middle", "ring", "little"}
    index = stats["index"]
    assert index.samples == len(samples)
    assert index.mean_error_rad == pytest.approx(float(error[:, 1].mean()))
    assert index.max_error_rad == pytest.approx(float(error[:, 1].max()))
    measured = np.array([s.measured_rad for s in samples])
    assert index.reached_flexion_rad == pytest.approx(float(measured[:, 1].max()), abs=5e-4)


def test_a_crashed_run_ends_at_its_last_stored_sample_not_at_the_restart(
    engine: Engine,
) -> None:
    """Issue 13, defect 11: a minute of downtime counted as therapy (``ended_at`` was the
    restart's time)."""
    rig = make_rig()
    sub = rig.loop.samples.subscribe(100_000)
    run_id = start_run(engine, "passive", "rbfnno", server_id="pc")
    rig.loop.run(2.5)
    SampleRecorder(engine, run_id).add(sub.drain())
    with Session(engine) as session, session.begin():  # the server was down for a minute
        run = session.get_one(SessionRun, run_id)
        run.started_at -= timedelta(seconds=60)
    assert abort_interrupted_runs(engine, "pc") == [run_id]
    with Session(engine) as session:
        run = session.get_one(SessionRun, run_id)
        assert run.ended_at is not None
        duration_s = (run.ended_at - run.started_at).total_seconds()
    assert duration_s == pytest.approx(load_samples(engine, run_id).t_s[-1], abs=1e-3)
    assert 2.0 < duration_s < 2.5


def test_a_server_restarting_sweeps_only_its_own_runs(engine: Engine) -> None:
    """Several servers on one database: a restart aborts the runs that server left live,
    not another's running session; runs from before servers were named, by any."""
    mine = start_run(engine, "passive", "rbfnno", server_id="room-2")
    theirs = start_run(engine, "passive", "rbfnno", server_id="room-3")
    legacy = start_run(engine, "passive", "rbfnno")
    assert abort_interrupted_runs(engine, "room-2") == [mine, legacy]
    with Session(engine) as session:
        assert session.get_one(SessionRun, theirs).status == "running"
        assert session.get_one(SessionRun, mine).status == "aborted"
    assert abort_interrupted_runs(engine, "room-3") == [theirs]


def test_repetitions_count_cycles_the_finger_made_once_each() -> None:
    t = np.arange(0, 8.0, 0.01)
    desired = np.tile((0.5 * (1 - np.cos(2 * np.pi * t / 4.0)))[:, None], (1, 5))  # 2 cycles
    measured = desired.copy()
    measured[:, 1] += 0.3 * np.sin(2 * np.pi * t * 3.0)  # bouncing through the thresholds
    measured[:, 2] = 0.1  # a finger the glove could not move
    measured[400:, 3] = 0.0  # a finger that stopped after the first cycle
    measured[:, 4] = np.nan
    desired[:, 0] = 0.0  # a finger left at rest
    got = repetitions(desired, measured)
    assert got.tolist() == [0, 2, 0, 1, 0]


def test_statistics_count_only_the_time_the_glove_was_tracking(engine: Engine) -> None:
    """A session paused half-way up a flexion (vented: the finger falls while the desired
    angle stands still) and then faulted by an emergency stop: Table 3's numbers, the
    reached flexion and ``active_s`` come from the tracking periods alone."""
    rig = make_rig()
    sub = rig.loop.samples.subscribe(1_000_000)
    run_id = start_run(engine, "passive", "rbfnno-ff")
    recorder = SampleRecorder(engine, run_id)
    for k in range(300):  # 3 s tracking, up to the peak of the first flexion
        rig.clock.advance(0.01)
        rig.loop.tick(k)
    rig.loop.pause()
    for k in range(300, 600):  # 3 s paused and vented at the peak
        rig.clock.advance(0.01)
        rig.loop.tick(k)
    rig.loop.resume()
    for k in range(600, 750):  # 1.5 s tracking again
        rig.clock.advance(0.01)
        rig.loop.tick(k)
    rig.supervisor.emergency_stop("test")
    for k in range(750, 1050):  # 3 s faulted, vented
        rig.clock.advance(0.01)
        rig.loop.tick(k)
    samples = sub.drain()
    recorder.add(samples)
    recorder.flush()
    finish_run(engine, run_id, "faulted")

    tracking = np.array([s.tracking for s in samples])
    # Tracking: not paused and the supervisor not faulted (the e-stop, or an alarm of its
    # own while the glove catches up after the pause).
    expected = np.array([s.safety_state == "ok" for s in samples])
    expected[300:600] = False
    assert tracking.tolist() == expected.tolist() and tracking.sum() > 350
    error = np.abs(np.array([s.error_rad for s in samples]))[:, 1]
    assert error[~tracking].mean() > 1.5 * error[tracking].mean()  # what the pauses would add
    with Session(engine) as session:
        run = session.get_one(SessionRun, run_id)
        index = next(s for s in run.statistics if s.finger == "index")
        assert run.active_s == pytest.approx(0.01 * tracking.sum())
        assert index.samples == tracking.sum()
        assert index.max_error_rad == pytest.approx(float(error[tracking].max()), abs=1e-3)
        assert index.mean_error_rad == pytest.approx(float(error[tracking].mean()), abs=1e-3)
    assert load_samples(engine, run_id).tracked.tolist() == tracking.tolist()


def test_chunks_from_before_the_tracking_bitmap_read_as_tracked_where_commanded() -> None:
    """A chunk stored by an older pamdash (format PDS1, no tracking bitmap) still decodes;
    its samples count as tracking where some chamber was commanded (migration 0006)."""
    n = 4
    channels = {name: np.zeros((n, 5)) for name, _ in CHANNELS}
    channels["command_a_kpa"][:2, 1] = 50.0
    old = _pds1(SampleBlock(np.arange(n, dtype=np.float64) / 100.0, channels))
    assert decode(old).tracked.tolist() == [True, True, False, False]


def _pds1(block: SampleBlock) -> bytes:
    """``block`` as a chunk of the format before the tracking bitmap (PDS1)."""
    new = encode(block)
    header = struct.Struct("<4sIId")
    _, count, n_channels, t0 = header.unpack_from(new)
    n = block.t_s.shape[0]
    body = zlib.decompress(new[header.size :])[: -((n + 7) // 8)]
    return header.pack(b"PDS1", count, n_channels, t0) + zlib.compress(body)


def test_migration_0006_recomputes_stored_runs_over_their_tracking_time(
    empty_database_url: str,
) -> None:
    """A run stored before 0006 (PDS1 chunks, statistics over every sample): upgrading
    recomputes its statistics over the samples where the glove was commanded and sets
    its tracking time; a run without samples is left alone."""
    upgrade(empty_database_url, "0005")
    engine = make_engine(empty_database_url)
    t = np.arange(400) / 100.0
    desired = np.tile(np.minimum(t, 2.0)[:, None] * 0.5, (1, 5))
    measured = desired - 0.01
    command = np.full((400, 5), 60.0)
    measured[200:] = 0.0  # vented from 2 s: the finger falls, nothing commanded
    command[200:] = 0.0
    channels = {
        "desired_rad": desired,
        "measured_rad": measured,
        "command_a_kpa": command,
        "command_b_kpa": command,
        "pressure_a_kpa": command,
        "pressure_b_kpa": command,
    }
    with engine.begin() as conn:
        conn.execute(
            text(
                "INSERT INTO session_run (id, mode, controller, status, started_at, "
                "ended_at, settings, end_reason) VALUES (1, 'passive', 'pid', "
                "'faulted', '2026-12-01 09:00:00+00:00', '2026-12-01 09:01:00+00:00', "
                "'{}', 'e-stop'), (2, 'passive', 'pid', 'aborted', "
                "'2026-12-01 10:00:00+00:00', '2026-12-01 10:00:05+00:00', '{}', "
                "'the glove did not start: no LSL stream')"
            )
        )
        conn.execute(
            text(
                "INSERT INTO sample_chunk (run_id, first_sequence, count, t_first_s, "
                "t_last_s, payload) VALUES (1, 1, 400, 0.0, 3.99, :p)"
            ),
            {"p": _pds1(SampleBlock(t, channels))},
        )
        for finger in ("thumb", "index", "middle", "ring", "little"):
            conn.execute(
                text(
                    "INSERT INTO finger_statistic (run_id, finger, samples, "
                    "max_error_rad, mean_error_rad, rmse_rad, reached_flexion_rad, "
                    "repetitions) VALUES (1, :f, 400, 1.0, 0.5, 0.7, 1.0, 0)"
                ),
                {"f": finger},
            )
    engine.dispose()
    upgrade(empty_database_url)
    engine = make_engine(empty_database_url)
    with Session(engine) as session:
        run = session.get_one(SessionRun, 1)
        assert run.active_s == pytest.approx(2.0)
        index = next(s for s in run.statistics if s.finger == "index")
        assert index.samples == 200
        assert index.max_error_rad == pytest.approx(0.01, abs=1e-3)
        assert index.reached_flexion_rad == pytest.approx(0.985, abs=1e-3)
        failed = session.get_one(SessionRun, 2)
        assert failed.status == "not_started" and failed.active_s is None  # 0007
    engine.dispose()

"""Bytes per session-hour of samples: compressed chunks against a row per sample and finger.

One hour of the passive protocol at 100 Hz with rbfnno-ff on the paper twin (the
compiled simulator, so it takes seconds), stored (a) as the recorder stores it, one
compressed chunk a second, and (b) as a plain SQLite table with a row per sample and
finger. Both in SQLite files; the file sizes are compared.

Run: ``.venv/bin/python benchmarks/bench_storage.py``.
"""

from __future__ import annotations

import os
import sqlite3
import tempfile
from pathlib import Path

from sqlalchemy.orm import Session

from backend.storage.codec import SampleBlock, encode
from backend.storage.database import make_engine, upgrade
from backend.storage.models import SampleChunk
from backend.storage.recorder import start_run
from pamcore.plant_config import PlantConfig
from pamcore.tracking import TrackingExperiment

HOUR_S = 3600.0
RATE_HZ = 100


def main() -> None:
    run = TrackingExperiment("rbfnno-ff", PlantConfig.paper_twin(), "passive", HOUR_S, 0.01).run()
    n = run.t_s.shape[0]
    channels = {
        "desired_rad": run.desired_rad,
        "measured_rad": run.measured_rad,
        "command_a_kpa": run.pressure_cmd_kpa[:, :, 0],
        "command_b_kpa": run.pressure_cmd_kpa[:, :, 1],
        "pressure_a_kpa": run.pressure_kpa[:, :, 0],
        "pressure_b_kpa": run.pressure_kpa[:, :, 1],
    }
    with tempfile.TemporaryDirectory() as tmp:
        chunked = Path(tmp) / "chunks.db"
        url = f"sqlite:///{chunked}"
        upgrade(url)
        engine = make_engine(url)
        run_id = start_run(engine, "passive", "rbfnno-ff")
        payload = 0
        with Session(engine) as session, session.begin():
            for first in range(0, n, RATE_HZ):
                rows = slice(first, min(first + RATE_HZ, n))
                block = SampleBlock(run.t_s[rows], {k: v[rows] for k, v in channels.items()})
                data = encode(block)
                payload += len(data)
                session.add(
                    SampleChunk(
                        run_id=run_id,
                        first_sequence=first + 1,
                        count=rows.stop - rows.start,
                        t_first_s=run.t_s[rows][0],
                        t_last_s=run.t_s[rows][-1],
                        payload=data,
                    )
                )
        engine.dispose()
        plain = Path(tmp) / "rows.db"
        with sqlite3.connect(plain) as db:
            db.execute(
                "CREATE TABLE sample (t_s REAL, finger INTEGER, desired_rad REAL, "
                "measured_rad REAL, command_a_kpa REAL, command_b_kpa REAL, "
                "pressure_a_kpa REAL, pressure_b_kpa REAL)"
            )
            cols = [channels[k] for k in channels]
            db.executemany(
                "INSERT INTO sample VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    (float(run.t_s[i]), f, *(float(c[i, f]) for c in cols))
                    for i in range(n)
                    for f in range(5)
                ),
            )
        chunk_bytes = os.path.getsize(chunked)
        row_bytes = os.path.getsize(plain)
    print(f"one session-hour: {n} samples × 5 fingers × 6 channels at {RATE_HZ} Hz")
    print(
        f"compressed chunks: {payload / 1e6:.2f} MB of payload, {chunk_bytes / 1e6:.2f} MB "
        f"SQLite file"
    )
    print(f"row per sample and finger: {row_bytes / 1e6:.1f} MB SQLite file")
    print(f"ratio rows / chunks (files): {row_bytes / chunk_bytes:.1f}×")


if __name__ == "__main__":
    main()

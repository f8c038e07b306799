"""What ``PRAGMA synchronous=FULL`` costs pamdash's writes on SQLite, against ``NORMAL``.

In WAL mode, NORMAL syncs only at checkpoints: a power loss can take the transactions
committed since the last one (more than the last second of samples). FULL syncs the WAL
on every commit. Measured here on a file on the working directory's disk (not /tmp,
which may be memory): the commit time of a second of samples (one compressed chunk, as
the recorder writes it) and of an API write (an audit row), each 200 times.

Run: ``.venv/bin/python benchmarks/bench_sqlite_sync.py``.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from sqlalchemy import event, text
from sqlalchemy.orm import Session

from backend.storage.codec import CHANNELS, SampleBlock, encode
from backend.storage.database import make_engine, upgrade
from backend.storage.models import AuditEntry, SampleChunk
from backend.storage.recorder import start_run

COMMITS = 200


def _chunk(run_id: int, k: int) -> SampleChunk:
    rng = np.random.default_rng(k)
    t = np.arange(100) / 100.0 + k
    block = SampleBlock(t, {name: rng.normal(0.5, 0.1, (100, 5)) for name, _ in CHANNELS})
    return SampleChunk(
        run_id=run_id,
        first_sequence=100 * k,
        count=100,
        t_first_s=t[0],
        t_last_s=t[-1],
        payload=encode(block),
    )


def measure(mode: str, directory: Path) -> tuple[float, float, float, float]:
    """Median and p99 commit times (ms) of a chunk and of an audit row, under ``mode``."""
    url = f"sqlite:///{directory / f'{mode}.db'}"
    upgrade(url)
    engine = make_engine(url)

    @event.listens_for(engine, "connect")
    def _mode(dbapi_connection: object, _record: object) -> None:
        dbapi_connection.execute(f"PRAGMA synchronous={mode}")  # type: ignore[attr-defined]

    with engine.connect() as conn:
        assert conn.execute(text("PRAGMA synchronous")).scalar() == {"NORMAL": 1, "FULL": 2}[mode]
    run_id = start_run(engine, "passive", "rbfnno")
    chunk_ms: list[float] = []
    audit_ms: list[float] = []
    for k in range(COMMITS):
        for times, row in (
            (chunk_ms, _chunk(run_id, k)),
            (
                audit_ms,
                AuditEntry(username="bench", action="read", resource="patient", detail=str(k)),
            ),
        ):
            t0 = time.perf_counter()
            with Session(engine) as db, db.begin():
                db.add(row)
            times.append((time.perf_counter() - t0) * 1e3)
    engine.dispose()

    def p99(xs: list[float]) -> float:
        return float(np.percentile(xs, 99))

    return statistics.median(chunk_ms), p99(chunk_ms), statistics.median(audit_ms), p99(audit_ms)


def main() -> None:
    with tempfile.TemporaryDirectory(dir=".") as tmp:
        print(
            f"{'mode':<8}{'chunk p50':>11}{'chunk p99':>11}{'audit p50':>11}{'audit p99':>11}  (ms)"
        )
        for mode in ("NORMAL", "FULL"):
            c50, c99, a50, a99 = measure(mode, Path(tmp))
            print(f"{mode:<8}{c50:>11.2f}{c99:>11.2f}{a50:>11.2f}{a99:>11.2f}")


if __name__ == "__main__":
    main()

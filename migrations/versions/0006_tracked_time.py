"""Session runs store the time the glove was tracking (``active_s``), and every ended
run's statistics are recomputed over that time only (start-up, pauses, faults and
vents left out).

Chunks stored before this revision carry no tracking bitmap; for them a sample counts
as tracking when some chamber was commanded above zero
(:func:`backend.storage.codec.commanded_from_pressures`).

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

from backend.storage.codec import SampleBlock, decode, join_blocks
from backend.storage.recorder import tracked_statistics

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None

STATISTIC_COLUMNS = (
    "samples",
    "max_error_rad",
    "mean_error_rad",
    "rmse_rad",
    "reached_flexion_rad",
    "repetitions",
)


def _block(conn: sa.Connection, run_id: int) -> SampleBlock | None:
    payloads = conn.execute(
        sa.text("SELECT payload FROM sample_chunk WHERE run_id = :run ORDER BY first_sequence"),
        {"run": run_id},
    ).scalars()
    blocks = [decode(p) for p in payloads]
    return join_blocks(blocks) if blocks else None


def upgrade() -> None:
    with op.batch_alter_table("session_run") as batch:
        batch.add_column(sa.Column("active_s", sa.Float(), nullable=True))
    conn = op.get_bind()
    ended = conn.execute(
        sa.text("SELECT id FROM session_run WHERE ended_at IS NOT NULL ORDER BY id")
    ).scalars()
    for run_id in list(ended):
        block = _block(conn, run_id)
        if block is None:
            continue
        statistics, active_s = tracked_statistics(block)
        conn.execute(
            sa.text("UPDATE session_run SET active_s = :a WHERE id = :run"),
            {"a": active_s, "run": run_id},
        )
        for stat in statistics:
            values = {c: getattr(stat, c) for c in STATISTIC_COLUMNS}
            conn.execute(
                sa.text(
                    "UPDATE finger_statistic SET "
                    + ", ".join(f"{c} = :{c}" for c in STATISTIC_COLUMNS)
                    + " WHERE run_id = :run AND finger = :finger"
                ),
                {**values, "run": run_id, "finger": stat.finger},
            )


def downgrade() -> None:
    with op.batch_alter_table("session_run") as batch:
        batch.drop_column("active_s")

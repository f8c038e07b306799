"""Active training: the assistance level and outcome of each finger in each repetition.

Revision ID: 0014
Revises: 0013
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0014"
down_revision = "0013"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "active_repetition",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "run_id",
            sa.Integer(),
            sa.ForeignKey("session_run.id", ondelete="CASCADE"),
            nullable=False,
        ),
        sa.Column("repetition", sa.Integer(), nullable=False),
        sa.Column("finger", sa.String(8), nullable=False),
        sa.Column("assistance", sa.Float(), nullable=False),
        sa.Column("next_assistance", sa.Float(), nullable=False),
        sa.Column("target_rad", sa.Float(), nullable=False),
        sa.Column("reached_rad", sa.Float(), nullable=True),
        sa.Column("shortfall", sa.Float(), nullable=False),
        sa.Column("success", sa.Boolean(), nullable=False),
        sa.Column("initiated_by", sa.String(8), nullable=False),
        sa.Column("t_s", sa.Float(), nullable=False),
        sa.UniqueConstraint("run_id", "repetition", "finger"),
    )
    op.create_index("ix_active_repetition_run_id", "active_repetition", ["run_id"])


def downgrade() -> None:
    op.drop_index("ix_active_repetition_run_id", table_name="active_repetition")
    op.drop_table("active_repetition")

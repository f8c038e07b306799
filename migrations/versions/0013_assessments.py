"""Glove assessments: range-of-motion records that wait for a therapist's confirmation, and
the resistance index per finger.

Existing range-of-motion records were entered by people: confirmed when measured.

Revision ID: 0013
Revises: 0012
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0013"
down_revision = "0012"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("range_of_motion") as batch:
        batch.add_column(sa.Column("confirmed_at", sa.DateTime(timezone=True), nullable=True))
        batch.add_column(sa.Column("confirmed_by_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("run_id", sa.Integer(), nullable=True))
        batch.create_foreign_key(
            "fk_range_of_motion_confirmed_by",
            "app_user",
            ["confirmed_by_id"],
            ["id"],
            ondelete="SET NULL",
        )
        batch.create_foreign_key(
            "fk_range_of_motion_run", "session_run", ["run_id"], ["id"], ondelete="SET NULL"
        )
    op.execute("UPDATE range_of_motion SET confirmed_at = measured_at")
    op.create_table(
        "resistance_index",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "patient_id",
            sa.Integer(),
            sa.ForeignKey("patient.id", ondelete="CASCADE"),
            nullable=False,
        ),
        sa.Column(
            "run_id",
            sa.Integer(),
            sa.ForeignKey("session_run.id", ondelete="SET NULL"),
            nullable=True,
        ),
        sa.Column("finger", sa.String(8), nullable=False),
        sa.Column("measured_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("method", sa.String(32), nullable=False),
        sa.Column("stiffness_n_m_rad", sa.Float(), nullable=False),
        sa.Column("velocity_n_m_s_rad", sa.Float(), nullable=False),
        sa.Column("slow_kpa", sa.Float(), nullable=False),
        sa.Column("fast_kpa", sa.Float(), nullable=False),
        sa.Column("slow_rad_s", sa.Float(), nullable=False),
        sa.Column("fast_rad_s", sa.Float(), nullable=False),
    )
    op.create_index("ix_resistance_index_patient_id", "resistance_index", ["patient_id"])


def downgrade() -> None:
    op.drop_index("ix_resistance_index_patient_id", "resistance_index")
    op.drop_table("resistance_index")
    with op.batch_alter_table("range_of_motion") as batch:
        batch.drop_constraint("fk_range_of_motion_run", type_="foreignkey")
        batch.drop_constraint("fk_range_of_motion_confirmed_by", type_="foreignkey")
        batch.drop_column("run_id")
        batch.drop_column("confirmed_by_id")
        batch.drop_column("confirmed_at")

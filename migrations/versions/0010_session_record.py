"""Session records: the therapist's notes and the patient's pain (0-10 numeric rating
scale) before and after a session.

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "session_record",
        sa.Column(
            "run_id",
            sa.Integer(),
            sa.ForeignKey("session_run.id", ondelete="CASCADE"),
            primary_key=True,
        ),
        sa.Column("notes", sa.Text(), nullable=False),
        sa.Column("pain_before_nrs", sa.Integer(), nullable=True),
        sa.Column("pain_after_nrs", sa.Integer(), nullable=True),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column(
            "updated_by_id",
            sa.Integer(),
            sa.ForeignKey("app_user.id", ondelete="SET NULL"),
            nullable=True,
        ),
    )


def downgrade() -> None:
    op.drop_table("session_record")

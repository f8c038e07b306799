"""Clinical scales entered by the therapist: Fugl-Meyer wrist and hand, Action Research
Arm Test, Box and Block Test, Modified Ashworth per finger.

Revision ID: 0012
Revises: 0011
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0012"
down_revision = "0011"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "clinical_scale",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "patient_id",
            sa.Integer(),
            sa.ForeignKey("patient.id", ondelete="CASCADE"),
            nullable=False,
        ),
        sa.Column("scale", sa.String(length=32), nullable=False),
        sa.Column("assessed_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("scores", sa.JSON(), nullable=False),
        sa.Column("notes", sa.Text(), nullable=True),
        sa.Column("entered_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column(
            "entered_by_id",
            sa.Integer(),
            sa.ForeignKey("app_user.id", ondelete="SET NULL"),
            nullable=True,
        ),
    )
    op.create_index(
        "ix_clinical_scale_patient_time", "clinical_scale", ["patient_id", "assessed_at"]
    )


def downgrade() -> None:
    op.drop_index("ix_clinical_scale_patient_time", table_name="clinical_scale")
    op.drop_table("clinical_scale")

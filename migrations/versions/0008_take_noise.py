"""Takes store the estimated noise of their markers and what it does to the angles.

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("take") as batch:
        batch.add_column(sa.Column("noise", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("take") as batch:
        batch.drop_column("noise")

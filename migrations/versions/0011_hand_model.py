"""The patient's hand as identified at a session's start (pamcore.hand_model): each
finger's stiffness and hysteresis, stored with the run so the next session can start
from it.

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0011"
down_revision = "0010"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("session_run") as batch:
        batch.add_column(sa.Column("hand_model", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("session_run") as batch:
        batch.drop_column("hand_model")

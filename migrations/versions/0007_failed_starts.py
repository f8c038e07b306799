"""A start that failed (the glove or the mirror source did not start) was stored as an
``aborted`` run; it is ``not_started``: an attempt kept for the audit, not a session.

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-17
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None

FAILED_START_REASON = "the glove did not start: %"
"""How ``SessionRegistry.start`` worded the end of a failed start until this revision."""


def upgrade() -> None:
    op.get_bind().execute(
        sa.text(
            "UPDATE session_run SET status = 'not_started' "
            "WHERE status = 'aborted' AND end_reason LIKE :reason"
        ),
        {"reason": FAILED_START_REASON},
    )


def downgrade() -> None:
    op.get_bind().execute(
        sa.text("UPDATE session_run SET status = 'aborted' WHERE status = 'not_started'")
    )

"""mocap seen: when a session's motion-capture bridge last reported (its readiness)

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-22 04:00:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.db

revision: str = "0010"
down_revision: str | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("therapy_session") as batch:
        batch.add_column(sa.Column("mocap_seen_at", app.db.UTCDateTime(timezone=True)))


def downgrade() -> None:
    with op.batch_alter_table("therapy_session") as batch:
        batch.drop_column("mocap_seen_at")

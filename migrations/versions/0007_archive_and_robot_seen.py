"""archive and devices seen: a clinic's archive flag, and when the robot and the scale last spoke

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-16 19:00:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.db

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("therapy_session") as batch:
        batch.add_column(sa.Column("archived_at", app.db.UTCDateTime(timezone=True)))
        batch.add_column(sa.Column("robot_seen_at", app.db.UTCDateTime(timezone=True)))
        batch.add_column(sa.Column("scale_seen_at", app.db.UTCDateTime(timezone=True)))


def downgrade() -> None:
    with op.batch_alter_table("therapy_session") as batch:
        batch.drop_column("scale_seen_at")
        batch.drop_column("robot_seen_at")
        batch.drop_column("archived_at")

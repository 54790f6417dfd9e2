"""mocap token: a session scored by motion capture has the capture device's token

Revision ID: 0006
Revises: 0004
Create Date: 2026-12-16 16:20:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("therapy_session") as batch:
        batch.add_column(sa.Column("mocap_token_hash", sa.String(length=64), nullable=True))
        batch.create_unique_constraint(
            batch.f("uq_therapy_session_mocap_token_hash"), ["mocap_token_hash"]
        )


def downgrade() -> None:
    with op.batch_alter_table("therapy_session") as batch:
        batch.drop_constraint(batch.f("uq_therapy_session_mocap_token_hash"), type_="unique")
        batch.drop_column("mocap_token_hash")

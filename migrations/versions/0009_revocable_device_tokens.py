"""revocable device tokens: a session's scale or robot token may be revoked (no hash)

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-16 21:40:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

DEVICES = ("scale_token_hash", "robot_token_hash")


def upgrade() -> None:
    with op.batch_alter_table("therapy_session") as batch:
        for column in DEVICES:
            batch.alter_column(column, existing_type=sa.String(length=64), nullable=True)


def downgrade() -> None:
    # A revoked token gets a value no token hashes to (not hex), unique per session.
    for column in DEVICES:
        op.execute(f"UPDATE therapy_session SET {column} = 'revoked-' || id WHERE {column} IS NULL")
    with op.batch_alter_table("therapy_session") as batch:
        for column in DEVICES:
            batch.alter_column(column, existing_type=sa.String(length=64), nullable=False)

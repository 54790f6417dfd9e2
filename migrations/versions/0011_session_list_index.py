"""session list index: the list's count read from an index, not from the session rows

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-22 16:00:00.000000
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0011"
down_revision: str | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # Its first column serves every lookup the clinician_id index served.
    op.create_index(
        "ix_therapy_session_listed", "therapy_session", ["clinician_id", "status", "archived_at"]
    )


def downgrade() -> None:

    op.drop_index("ix_therapy_session_listed", table_name="therapy_session")

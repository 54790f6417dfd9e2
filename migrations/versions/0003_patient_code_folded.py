"""patient codes unique ignoring case, enforced by the database (a unique index on lower(code))

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16 17:00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

INDEX = "uq_patient_code_folded"


def upgrade() -> None:
    clashes = op.get_bind().execute(
        sa.text(
            "SELECT lower(code) FROM patient GROUP BY lower(code) HAVING count(*) > 1 "
            "ORDER BY 1 LIMIT 5"
        )
    )
    folded = [row[0] for row in clashes]
    if folded:
        raise RuntimeError(
            "patient codes that differ only in case name one patient on paper; rename all but "
            f"one of each before upgrading: {', '.join(folded)}"
        )
    op.create_index(INDEX, "patient", [sa.text("lower(code)")], unique=True)


def downgrade() -> None:
    op.drop_index(INDEX, table_name="patient")

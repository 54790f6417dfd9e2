"""session summary: the list's columns and the next window end of running live sessions

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16 16:15:00.000000
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.db

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("therapy_session", schema=None) as batch_op:
        batch_op.add_column(sa.Column("started_at", app.db.UTCDateTime(timezone=True)))
        batch_op.add_column(sa.Column("ended_at", app.db.UTCDateTime(timezone=True)))
        batch_op.add_column(
            sa.Column("windows_closed", sa.Integer(), nullable=False, server_default="0")
        )
        batch_op.add_column(sa.Column("behaviour", sa.JSON(), nullable=True))
        batch_op.add_column(
            sa.Column("active_seconds", sa.Double(), nullable=False, server_default="0")
        )
        batch_op.add_column(sa.Column("window_ends_at", app.db.UTCDateTime(timezone=True)))
        batch_op.create_index(
            batch_op.f("ix_therapy_session_window_ends_at"), ["window_ends_at"], unique=False
        )
        batch_op.create_index(
            batch_op.f("ix_therapy_session_created_at"), ["created_at"], unique=False
        )
    backfill()
    with op.batch_alter_table("therapy_session", schema=None) as batch_op:
        batch_op.alter_column("windows_closed", server_default=None)
        batch_op.alter_column("active_seconds", server_default=None)


def backfill() -> None:
    """Existing sessions' summaries, from their logs and stored state, as the service keeps them."""
    from app.sessions.summary import summary_of_log

    bind = op.get_bind()
    session = sa.table(
        "therapy_session",
        sa.column("id", sa.Integer),
        sa.column("state", sa.JSON),
        sa.column("started_at", app.db.UTCDateTime),
        sa.column("ended_at", app.db.UTCDateTime),
        sa.column("windows_closed", sa.Integer),
        sa.column("behaviour", sa.JSON),
        sa.column("active_seconds", sa.Double),
        sa.column("window_ends_at", app.db.UTCDateTime),
    )
    event = sa.table(
        "session_event",
        sa.column("session_id", sa.Integer),
        sa.column("seq", sa.Integer),
        sa.column("type", sa.String),
        sa.column("at", app.db.UTCDateTime),
        sa.column("data", sa.JSON),
    )
    for session_id, state in bind.execute(sa.select(session.c.id, session.c.state)).all():
        entries = bind.execute(
            sa.select(event.c.type, event.c.at, event.c.data)
            .where(event.c.session_id == session_id)
            .order_by(event.c.seq)
        ).all()
        values = summary_of_log(state, entries)
        bind.execute(sa.update(session).where(session.c.id == session_id).values(**values))


def downgrade() -> None:
    with op.batch_alter_table("therapy_session", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_therapy_session_created_at"))
        batch_op.drop_index(batch_op.f("ix_therapy_session_window_ends_at"))
        batch_op.drop_column("window_ends_at")
        batch_op.drop_column("active_seconds")
        batch_op.drop_column("behaviour")
        batch_op.drop_column("windows_closed")
        batch_op.drop_column("ended_at")
        batch_op.drop_column("started_at")

"""Mail sent outside the request path: the outbox the web processes' mail senders empty.

Revision ID: 0006
Revises: 0005
"""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "mail_outbox",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("kind", sa.String(16), nullable=False),
        sa.Column("created_at", sa.Float, nullable=False),
        sa.Column("team_id", sa.Integer, sa.ForeignKey("teams.id", ondelete="CASCADE"), nullable=True),
        sa.Column("recipient", sa.String(200), nullable=True),
        sa.Column("request", sa.Text, nullable=False),
        sa.Column("claimed_at", sa.Float, nullable=True),
        sa.Column("done_at", sa.Float, nullable=True),
        sa.Column("outcome", sa.String(16), nullable=True),
    )
    op.create_index("ix_mail_outbox_done", "mail_outbox", ["done_at"])
    op.create_index("ix_mail_outbox_recipient", "mail_outbox", ["recipient", "created_at"])


def downgrade() -> None:
    op.drop_index("ix_mail_outbox_recipient", table_name="mail_outbox")
    op.drop_index("ix_mail_outbox_done", table_name="mail_outbox")
    op.drop_table("mail_outbox")

"""The guard of hidden ground truth: each phase's coverage rule and the decimals of the ranking
metrics teams see before the final reveal. Phases made before keep their behaviour for coverage
(no rule) and show one decimal.

Revision ID: 0005
Revises: 0004
"""

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # plain ADD COLUMN (see 0004: a batch rebuild of ``phases`` on SQLite would cascade-delete)
    op.add_column("phases", sa.Column("min_coverage", sa.Float, nullable=False, server_default="0"))
    op.add_column("phases", sa.Column("shown_decimals", sa.Integer, nullable=False, server_default="1"))


def downgrade() -> None:
    with op.batch_alter_table("phases") as b:
        b.drop_column("shown_decimals")
        b.drop_column("min_coverage")

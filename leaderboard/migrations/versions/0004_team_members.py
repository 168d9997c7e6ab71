"""Teams with members (each member has its own tokens; submissions and recovery codes name one),
and the phase option that shows per-video scores of hidden ground truth.

Every existing team gets one member, its owner (named after the team, with the team's contact
e-mail): the team's tokens become the owner's, and so do its submissions.

Revision ID: 0004
Revises: 0003
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    members = op.create_table(
        "members",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("team_id", sa.Integer, sa.ForeignKey("teams.id", ondelete="CASCADE"), nullable=False),
        sa.Column("name", sa.String(100), nullable=False),
        sa.Column("email", sa.String(200), nullable=False),
        sa.Column("owner", sa.Boolean, nullable=False),
        sa.Column("created_at", sa.Float, nullable=False),
        sa.Column("removed_at", sa.Float, nullable=True),
    )
    op.create_index("ix_members_team", "members", ["team_id"])
    # Plain ADD COLUMN, no batch: on SQLite a batch rebuild drops the old table, and dropping
    # ``phases`` would cascade-delete every submission. SQLite cannot add a foreign key to an
    # existing table without that rebuild, so the constraints are added on PostgreSQL only.
    for table, ondelete in (("tokens", "CASCADE"), ("submissions", "SET NULL"), ("recoveries", "CASCADE")):
        op.add_column(table, sa.Column("member_id", sa.Integer, nullable=True))
        if op.get_bind().dialect.name != "sqlite":
            op.create_foreign_key(f"fk_{table}_member", table, "members", ["member_id"], ["id"], ondelete=ondelete)
    op.add_column("phases", sa.Column("show_per_video", sa.Boolean, nullable=False, server_default=sa.false()))

    conn = op.get_bind()
    teams = sa.table("teams", sa.column("id", sa.Integer), sa.column("name", sa.String),
                     sa.column("contact", sa.String), sa.column("created_at", sa.Float))
    tokens = sa.table("tokens", sa.column("team_id", sa.Integer), sa.column("member_id", sa.Integer))
    submissions = sa.table("submissions", sa.column("team_id", sa.Integer), sa.column("member_id", sa.Integer))
    recoveries = sa.table("recoveries", sa.column("team_id", sa.Integer), sa.column("member_id", sa.Integer))
    for team in conn.execute(sa.select(teams.c.id, teams.c.name, teams.c.contact, teams.c.created_at)).all():
        mid = conn.execute(sa.insert(members).values(team_id=team.id, name=team.name[:100],
                                                     email=(team.contact or "")[:200], owner=True,
                                                     created_at=team.created_at)).inserted_primary_key[0]
        for t in (tokens, submissions, recoveries):
            conn.execute(sa.update(t).where(t.c.team_id == team.id).values(member_id=mid))


def downgrade() -> None:
    with op.batch_alter_table("phases") as b:
        b.drop_column("show_per_video")
    for table in ("recoveries", "submissions", "tokens"):
        if op.get_bind().dialect.name != "sqlite":
            op.drop_constraint(f"fk_{table}_member", table, type_="foreignkey")
        with op.batch_alter_table(table) as b:
            b.drop_column("member_id")
    op.drop_index("ix_members_team", table_name="members")
    op.drop_table("members")
